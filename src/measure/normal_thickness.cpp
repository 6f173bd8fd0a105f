#include "pipewall/measure/normal_thickness.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/closest_point.h"
#include "measure/detail/embree_scene.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr char kWhere[] = "measure.normal_thickness";

// A triangle's bounding sphere and plane. A point's distance to the triangle is at least
// sqrt(h² + max(0, m - radius)²), h its distance to the plane and m the in-plane distance from its
// projection to the centre. The query sphere sits on a curved wall whose triangles' axis-aligned
// boxes are loose: of the ~56 triangles Embree hands over per query (h57 outer wall) ~40 have a
// box within the answer, ~4 pass this bound.
struct TriangleBound {
    Eigen::Vector3d centre;
    double radius;
    Eigen::Vector3d normal;  ///< unit; zero for a degenerate triangle (the sphere bound remains)
};

std::vector<TriangleBound> TriangleBounds(const TriangleMesh& mesh) {
    std::vector<TriangleBound> bounds(mesh.triangles.size());
    tbb::parallel_for(std::size_t{0}, bounds.size(), [&](std::size_t t) {
        const Eigen::Vector3i& tri = mesh.triangles[t];
        const Eigen::Vector3d a = mesh.vertices[std::size_t(tri[0])].cast<double>();
        const Eigen::Vector3d b = mesh.vertices[std::size_t(tri[1])].cast<double>();
        const Eigen::Vector3d c = mesh.vertices[std::size_t(tri[2])].cast<double>();
        TriangleBound& bound = bounds[t];
        bound.centre = (a + b + c) / 3.0;
        bound.radius = std::sqrt(std::max({(a - bound.centre).squaredNorm(),
                                           (b - bound.centre).squaredNorm(),
                                           (c - bound.centre).squaredNorm()}));
        const Eigen::Vector3d n = (b - a).cross(c - a);
        const double length = n.norm();
        bound.normal = length > 0.0 ? Eigen::Vector3d(n / length) : Eigen::Vector3d::Zero();
    });
    return bounds;
}

struct Query {
    const TriangleMesh* mesh;
    const std::vector<TriangleBound>* bounds;
    Eigen::Vector3d point;  // pipe frame
    double best;            // nearest distance so far; starts at the search bound
};

bool VisitTriangle(RTCPointQueryFunctionArguments* args) {
    auto* q = static_cast<Query*>(args->userPtr);
    const TriangleBound& bound = (*q->bounds)[args->primID];
    // The margin keeps every triangle whose distance could tie the best within rounding.
    const double limit2 = q->best * q->best * (1.0 + 1e-12);
    const Eigen::Vector3d pc = q->point - bound.centre;
    const double h = bound.normal.dot(pc);
    if (h * h > limit2) return false;
    const double m = std::sqrt(std::max(0.0, pc.squaredNorm() - h * h)) - bound.radius;
    if (m > 0.0 && h * h + m * m > limit2) return false;
    const Eigen::Vector3i& tri = q->mesh->triangles[args->primID];
    const auto vertex = [&](int v) { return q->mesh->vertices[std::size_t(v)].cast<double>(); };
    const Eigen::Vector3d nearest =
        detail::ClosestPointOnTriangle(q->point, vertex(tri[0]), vertex(tri[1]), vertex(tri[2]));
    const double d = (nearest - q->point).norm();
    if (d >= q->best) return false;
    q->best = d;
    // A shrinking radius prunes the rest of the traversal.
    if (d < args->query->radius) {
        args->query->radius = static_cast<float>(d);
        return true;
    }
    return false;
}

}  // namespace

std::vector<float> NormalThickness(const ThicknessMap& map, const TriangleMesh& outer_wall) {
    const MapGrid& g = map.grid;
    ValidateGrid(g, kWhere);
    if (map.inner_radius.size() != g.size() || map.thickness.size() != g.size()) {
        throw InputError(std::string(kWhere) + ": the map needs its thickness and inner_radius layers");
    }
    detail::EmbreeScene scene({&outer_wall}, {"outer_wall"}, kWhere);
    scene.Commit();
    const std::vector<TriangleBound> bounds = TriangleBounds(outer_wall);
    std::vector<float> normal(g.size(), std::numeric_limits<float>::quiet_NaN());
    tbb::parallel_for(tbb::blocked_range<int>(0, g.n_x), [&](const tbb::blocked_range<int>& rows) {
        RTCPointQueryContext context;
        for (int i = rows.begin(); i < rows.end(); ++i) {
            for (int j = 0; j < g.n_theta; ++j) {
                const std::size_t k = g.Index(i, j);
                const double radial = map.thickness[k], r_in = map.inner_radius[k];
                if (!std::isfinite(radial) || !std::isfinite(r_in)) continue;
                // A little beyond the radial thickness: the outer hit itself must be found.
                const double reach = radial * (1.0 + 1e-4) + 1e-3;
                Query q{&outer_wall, &bounds,
                        {g.X(i), r_in * std::cos(g.Theta(j)), r_in * std::sin(g.Theta(j))}, reach};
                RTCPointQuery query;
                query.x = static_cast<float>(q.point.x() - scene.x_offset());
                query.y = static_cast<float>(q.point.y());
                query.z = static_cast<float>(q.point.z());
                query.time = 0.0f;
                query.radius = static_cast<float>(reach);
                rtcInitPointQueryContext(&context);
                rtcPointQuery(scene.scene(), &query, &context, VisitTriangle, &q);
                normal[k] = static_cast<float>(std::min(q.best, radial));
            }
        }
    });
    scene.ThrowOnError("point queries");
    return normal;
}

}  // namespace pipewall
