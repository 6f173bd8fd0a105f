#pragma once

#include <cstdint>

#include "pipewall/types.h"

namespace pipewall {

/// How EstimatePointResolution samples the cloud.
struct PointResolutionParams {
    /// Fraction of the points sampled, in (0, 1]; the paper found 5–10 % representative.
    /// At least min(1000, n) points are sampled whatever the fraction.
    double sample_fraction = 0.05;
    /// Seed of the std::mt19937 that draws the sample; the estimate is deterministic per seed.
    std::uint32_t seed = 1;
    /// false: 3D nearest-neighbour distance (the sensible default). true: the paper's variant,
    /// |x_nn - x_p| for the 3D nearest neighbour p_nn of each sampled point p, i.e. the spacing
    /// measured along the pipe axis only. (The nearest neighbour *in x alone* is not used: on a
    /// dense scan it degenerates to length / n.)
    bool axis_only_x = false;

    /// Throws ConfigError `point_resolution: ...` when sample_fraction is outside (0, 1].
    void Validate() const;
};

/// Point resolution of paper §2.3: the mean nearest-neighbour distance, mm, over a uniform random
/// sample (without replacement) of the points. Exact duplicates count as distance 0.
/// Throws ConfigError on invalid params, InputError when the cloud has fewer than 2 points or a
/// non-finite point.
double EstimatePointResolution(const PointCloud& cloud, const PointResolutionParams& params = {});

}  // namespace pipewall
