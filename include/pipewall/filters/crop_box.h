#pragma once

#include <Eigen/Core>

#include "pipewall/filters/filter_result.h"
#include "pipewall/types.h"

namespace pipewall {

/// Axis-aligned bounding-box crop of paper §2.3 ("filters.crop"): no rotation or translation.
struct CropBoxParams {
    /// Lower corner of the box, mm; must be <= `max` on every axis.
    Eigen::Vector3f min{Eigen::Vector3f::Constant(-1000.0f)};
    /// Upper corner of the box, mm.
    Eigen::Vector3f max{Eigen::Vector3f::Constant(1000.0f)};
    /// false: keep the points inside the box (bounds inclusive); true: keep the points outside.
    bool negative = false;

    /// Throws ConfigError `filters.crop: ...` when a corner is not finite or min > max.
    void Validate() const;
};

/// Keeps the points with min <= p <= max on all three axes (or the others when `negative`), in
/// input order. Throws ConfigError on invalid params, InputError on an empty cloud or a
/// non-finite point. An empty result is not an error (the box may simply miss the cloud).
FilterResult CropBox(const PointCloud& cloud, const CropBoxParams& params = {});

}  // namespace pipewall
