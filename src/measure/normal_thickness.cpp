#include "pipewall/measure/normal_thickness.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "measure/detail/embree_scene.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr char kWhere[] = "measure.normal_thickness";

// The nearest point of triangle abc to p (Ericson, Real-Time Collision Detection §5.1.5), in
// double: the distances it compares are differences of radii hundreds of mm long.
Eigen::Vector3d ClosestOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                  const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
    const double d1 = ab.dot(ap), d2 = ac.dot(ap);
    if (d1 <= 0.0 && d2 <= 0.0) return a;
    const Eigen::Vector3d bp = p - b;
    const double d3 = ab.dot(bp), d4 = ac.dot(bp);
    if (d3 >= 0.0 && d4 <= d3) return b;
    const double vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + ab * (d1 / (d1 - d3));
    const Eigen::Vector3d cp = p - c;
    const double d5 = ab.dot(cp), d6 = ac.dot(cp);
    if (d6 >= 0.0 && d5 <= d6) return c;
    const double vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + ac * (d2 / (d2 - d6));
    const double va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    const double denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

struct Query {
    const TriangleMesh* mesh;
    double x_offset;
    Eigen::Vector3d point;  // pipe frame
    double best = std::numeric_limits<double>::infinity();
};

bool VisitTriangle(RTCPointQueryFunctionArguments* args) {
    auto* q = static_cast<Query*>(args->userPtr);
    const Eigen::Vector3i& tri = q->mesh->triangles[args->primID];
    const auto vertex = [&](int v) { return q->mesh->vertices[std::size_t(v)].cast<double>(); };
    const double d = (ClosestOnTriangle(q->point, vertex(tri[0]), vertex(tri[1]), vertex(tri[2])) - q->point).norm();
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
    std::vector<float> normal(g.size(), std::numeric_limits<float>::quiet_NaN());
    tbb::parallel_for(tbb::blocked_range<int>(0, g.n_x), [&](const tbb::blocked_range<int>& rows) {
        RTCPointQueryContext context;
        for (int i = rows.begin(); i < rows.end(); ++i) {
            for (int j = 0; j < g.n_theta; ++j) {
                const std::size_t k = g.Index(i, j);
                const double radial = map.thickness[k], r_in = map.inner_radius[k];
                if (!std::isfinite(radial) || !std::isfinite(r_in)) continue;
                Query q{&outer_wall, scene.x_offset(),
                        {g.X(i), r_in * std::cos(g.Theta(j)), r_in * std::sin(g.Theta(j))}};
                RTCPointQuery query;
                query.x = static_cast<float>(q.point.x() - q.x_offset);
                query.y = static_cast<float>(q.point.y());
                query.z = static_cast<float>(q.point.z());
                query.time = 0.0f;
                // A little beyond the radial thickness: the outer hit itself must be found.
                query.radius = static_cast<float>(radial * (1.0 + 1e-4) + 1e-3);
                rtcInitPointQueryContext(&context);
                rtcPointQuery(scene.scene(), &query, &context, VisitTriangle, &q);
                if (std::isfinite(q.best)) normal[k] = static_cast<float>(std::min(q.best, radial));
            }
        }
    });
    scene.ThrowOnError("point queries");
    return normal;
}

}  // namespace pipewall
