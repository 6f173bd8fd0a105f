#include "pipewall/recon/normals.h"

#include <cmath>
#include <sstream>
#include <string>

#include "core/knn.h"
#include "pipewall/error.h"
#include "recon/detail/pca_normals.h"
#include "recon/detail/str.h"
#include "recon/detail/wall_normals.h"

namespace pipewall {

namespace {

using detail::Str;

void CheckWall(Wall wall) {
    if (wall == Wall::kUnknown)
        throw ConfigError("recon.normals: wall must be kInner or kOuter, got kUnknown");
}

// Unit radial direction of p in the pipe frame (axis = x); zero on the axis.
Eigen::Vector3d RadialOf(const Eigen::Vector3f& p) {
    const Eigen::Vector3d e(0.0, p.y(), p.z());
    const double len = e.norm();
    return len > 0.0 ? Eigen::Vector3d(e / len) : Eigen::Vector3d::Zero();
}

NormalsReport Orient(PointCloud& cloud, Wall wall, const NormalParams& params,
                     const detail::KNearest& knn) {
    const double want = wall == Wall::kOuter ? 1.0 : -1.0;
    return detail::OrientByPrior(cloud, params.unsure_threshold, knn, [&](std::size_t i) {
        return Eigen::Vector3d(want * RadialOf(cloud.points[i]));
    });
}

}  // namespace

void NormalParams::Validate() const {
    if (k < 3) throw ConfigError("recon.normals: k must be >= 3, got " + Str(k));
    if (!(unsure_threshold >= 0.0 && unsure_threshold < 1.0))
        throw ConfigError("recon.normals: unsure_threshold must be in [0, 1), got " +
                          Str(unsure_threshold));
    if (!(max_plane_distance > 0.0))
        throw ConfigError("recon.normals: max_plane_distance must be > 0, got " +
                          Str(max_plane_distance));
}

NormalsReport EstimateWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params) {
    detail::KNearest kept_neighbours;
    return detail::EstimateWallNormals(wall_points, wall, params, kept_neighbours);
}

namespace detail {

NormalsReport EstimateWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params,
                                  KNearest& kept_neighbours) {
    params.Validate();
    CheckWall(wall);
    const std::size_t n = wall_points.size();
    if (n < 3) throw InputError("recon.normals: at least 3 points are needed, got " + Str(n));
    const KNearest knn = FindKNearest(wall_points.points, params.k);
    // Coincident neighbours give no plane: fall back on the radial direction.
    std::vector<float> plane_distances;
    wall_points.normals = FitPcaNormals(
        wall_points.points, knn, [&](std::size_t i) { return RadialOf(wall_points.points[i]); },
        &plane_distances);
    NormalsReport report = Orient(wall_points, wall, params, knn);
    std::vector<std::uint32_t> kept;
    kept.reserve(n);
    for (std::size_t i = 0; i < n; ++i) {
        if (!(plane_distances[i] <= params.max_plane_distance)) continue;
        wall_points.points[kept.size()] = wall_points.points[i];
        wall_points.normals[kept.size()] = wall_points.normals[i];
        kept.push_back(static_cast<std::uint32_t>(i));
    }
    report.off_surface = n - kept.size();
    wall_points.points.resize(kept.size());
    wall_points.normals.resize(kept.size());
    kept_neighbours = KeptNearest(knn, kept, wall_points.points);
    return report;
}

}  // namespace detail

NormalsReport OrientWallNormals(PointCloud& wall_points, Wall wall, const NormalParams& params) {
    params.Validate();
    CheckWall(wall);
    if (!wall_points.has_normals())
        throw InputError("recon.normals: normals are required, got " +
                         Str(wall_points.normals.size()) + " normals for " +
                         Str(wall_points.size()) + " points");
    const detail::KNearest knn = detail::FindKNearest(wall_points.points, params.k);
    return Orient(wall_points, wall, params, knn);
}

}  // namespace pipewall
