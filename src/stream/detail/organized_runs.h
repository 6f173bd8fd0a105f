#pragma once

// The pipewall implementations FilterFrame dispatches to; each fills `result` (started by
// StartResult) with the filtered frame.

#include "pipewall/stream/organized_filters.h"

namespace pipewall::detail {

/// Exact SOR on an organized frame when window == 0; WindowedOutlierParams' approximation over
/// the window of half-width `window` otherwise (organized_sor.cpp).
void RunStatisticalOrganized(const Frame& frame, const StatisticalOutlierParams& params,
                             int window, FrameFilterResult& result);

/// ROR on an organized frame (organized_ror.cpp).
void RunRadiusOrganized(const Frame& frame, const RadiusOutlierParams& params,
                        FrameFilterResult& result);

/// The voxel grid on the finite points of any frame (frame_voxel_grid.cpp).
void RunFrameVoxelGrid(const Frame& frame, const VoxelGridParams& params,
                       FrameFilterResult& result);

}  // namespace pipewall::detail
