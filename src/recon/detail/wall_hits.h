#pragma once

#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"
#include "recon/detail/point_grid.h"

namespace pipewall::detail {

/// A PointGrid of cell `cell_size` over one wall's points, anchored at their bounds' corner.
/// Throws InputError (`<where>: <wall> point <i> must be finite ...`) for a NaN or infinite point.
inline PointGrid WallPointGrid(const PointCloud& cloud, double cell_size, const std::string& where,
                               const char* wall) {
    for (std::size_t i = 0; i < cloud.points.size(); ++i)
        if (!cloud.points[i].allFinite())
            throw InputError(where + ": " + wall + " point " + std::to_string(i) +
                             " must be finite, got a NaN or infinite coordinate");
    const Aabb box = BoundsOf(cloud.points);
    const Eigen::Vector3d origin =
        box.valid() ? Eigen::Vector3d(box.min.cast<double>()) : Eigen::Vector3d::Zero();
    return PointGrid(cloud.points, cell_size, origin);
}

/// Each point of `cloud` with its `value`, in `grid`'s cell order (position q holds point
/// grid.order()[q]): the per-hit loops then read one contiguous array instead of following the
/// order through the cloud and the values.
inline std::vector<Eigen::Vector4f> PointsInCellOrder(const PointGrid& grid, const PointCloud& cloud,
                                                      const std::vector<float>& value) {
    std::vector<Eigen::Vector4f> ordered(grid.order().size());
    for (std::size_t q = 0; q < ordered.size(); ++q) {
        const std::uint32_t index = grid.order()[q];
        ordered[q] << cloud.points[index], value[index];
    }
    return ordered;
}

/// Throws InputError naming `where` unless the map has grid-sized thickness and radius layers:
/// a wall hit is the axis point plus its radius along the ray.
inline void RequireRadiusLayers(const ThicknessMap& map, const std::string& where) {
    const std::size_t n = map.grid.size();
    if (map.thickness.size() != n || map.inner_radius.size() != n || map.outer_radius.size() != n) {
        throw InputError(where + ": the map needs thickness, inner_radius and outer_radius layers of " +
                         std::to_string(n) + " pixels, got " + std::to_string(map.thickness.size()) +
                         ", " + std::to_string(map.inner_radius.size()) + ", " +
                         std::to_string(map.outer_radius.size()));
    }
}

}  // namespace pipewall::detail
