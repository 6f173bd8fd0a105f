#include "pipewall/measure/normal_thickness.h"

#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <cmath>
#include <limits>

#include "core/closest_point.h"
#include "measure/detail/embree_scene.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr char kWhere[] = "measure.normal_thickness";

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
