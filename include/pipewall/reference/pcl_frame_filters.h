#pragma once

#include "pipewall/stream/organized_filters.h"

namespace pipewall {

/// FilterFrame run by PCL: pcl::PassThrough, VoxelGrid, StatisticalOutlierRemoval or
/// RadiusOutlierRemoval on the frame's finite points (a dense cloud, so PCL searches a k-d tree,
/// not its approximate OrganizedNeighbor); the windowed SOR runs PCL's exact one. The reference
/// FilterFrame is compared with (`stream send --pcl`, `filter-sweep`, the tests and benchmarks):
/// this target is linked by those only, not by the library's modules.
///
/// Throws what FilterFrame throws, ConfigError for a radius pass-through (PCL has no such field)
/// and InputError for a voxel grid whose indices overflow PCL's 32 bits (PCL would return the
/// cloud unfiltered).
FrameFilterResult FilterFrameWithPcl(const Frame& frame, const FrameFilterParams& params);

}  // namespace pipewall
