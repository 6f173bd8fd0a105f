#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/kd_tree.h"
#include "pipewall/filters/point_resolution.h"
#include "pipewall/types.h"

namespace pipewall::detail {

/// A resolution estimate and the sample it was measured on.
struct ResolutionSample {
    double resolution = 0.0;             ///< mean nearest-neighbour distance (or x gap), mm
    std::vector<std::uint32_t> indices;  ///< the sampled point indices
};

/// EstimatePointResolution on an already built tree (params already validated, >= 2 points).
ResolutionSample SampleResolution(const PointTree& tree, const PointResolutionParams& params);

}  // namespace pipewall::detail
