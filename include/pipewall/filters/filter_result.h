#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/types.h"

namespace pipewall {

/// What every filter returns (Open3D's `tuple<PointCloud, mask>` plus counts and timing).
struct FilterResult {
    /// The filtered cloud, mm. Normals are carried along when the input has them.
    PointCloud cloud;
    /// Input indices of the kept points, ascending, so `cloud.points[i] == in.points[kept_indices[i]]`.
    /// Empty for the voxel grid, whose output points are new centroids.
    std::vector<std::uint32_t> kept_indices;
    std::size_t points_in = 0;   ///< size of the input cloud
    std::size_t points_out = 0;  ///< size of `cloud`
    double seconds = 0.0;        ///< wall time of the filter, including any auto parameter estimate
    /// Human-readable summary of the parameters actually used, e.g. the radius an auto rule chose.
    std::string detail;
};

}  // namespace pipewall
