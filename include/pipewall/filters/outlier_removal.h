#pragma once

#include "pipewall/filters/filter_result.h"
#include "pipewall/filters/point_resolution.h"
#include "pipewall/types.h"

namespace pipewall {

/// Radius outlier removal of paper §2.3 ("filters.ror").
struct RadiusOutlierParams {
    /// Search radius r_ROR, mm (>= 0). 0 = auto: radius_factor × EstimatePointResolution(cloud).
    double radius = 0.0;
    /// Auto radius in units of the point resolution (> 0). Measured on a dense pipe scan voxel
    /// filtered at 1 mm (resolution 0.59 mm, the centroids of neighbouring voxels can be close):
    /// with min_neighbors 4, factor 2.5 removes 0.02 % of the wall points and 3.0 removes none;
    /// on a sparse Poisson-random surface (resolution 0.96 mm) 3.0 removes 1 %.
    double radius_factor = 3.0;
    /// A point needs at least this many other points within `radius` to be kept (>= 1). The
    /// default removes isolated points and clusters of up to 4 points; larger clusters are left
    /// to the statistical filter.
    int min_neighbors = 4;
    /// Sampling of the auto radius; unused when `radius` > 0.
    PointResolutionParams resolution;

    /// Throws ConfigError `filters.ror: ...` naming the offending key.
    void Validate() const;
};

/// Removes the points with fewer than `min_neighbors` other points p_j at squared distance
/// |p - p_j|² <= radius² (squared distance summed in float, compared in double), exactly like
/// pcl::RadiusOutlierRemoval on a dense cloud, so the kept indices are equal. Kept points keep
/// their input order and their normals. Runs in parallel (TBB) on a k-d tree (nanoflann).
/// `detail` names the radius used. Throws ConfigError on invalid params; InputError on an empty
/// cloud, a non-finite point, or when every point would be removed (with a hint).
FilterResult RemoveRadiusOutliers(const PointCloud& cloud, const RadiusOutlierParams& params = {});

/// Statistical outlier removal (Rusu et al. 2008; paper §2.3, "filters.sor").
struct StatisticalOutlierParams {
    /// K, the number of nearest neighbours (excluding the point itself) whose mean distance is
    /// scored (>= 0). 0 = auto: the median, over the resolution sample, of the number of other
    /// points within radius_factor × resolution, clamped to [4, 64]. With the default factor this
    /// gives K = 15 on a dense pipe scan voxel filtered at 1 mm and K = 9 on a sparse
    /// Poisson-random surface (paper 2 used K = 10).
    int mean_k = 0;
    /// Auto K neighbourhood in units of the point resolution (> 0); unused when mean_k > 0.
    double radius_factor = 3.0;
    /// m: a point is an outlier when its mean K-neighbour distance exceeds mean + m·std of those
    /// distances over the cloud (any finite value). 5, not PDAL's 2: the threshold is global, and
    /// at m = 2 it removes whole sparse stretches of a pipe scan (benchmarks/results/tuning.md).
    double multiplier = 5.0;
    /// Sampling of the auto K; unused when mean_k > 0.
    PointResolutionParams resolution;

    /// Throws ConfigError `filters.sor: ...` naming the offending key.
    void Validate() const;
};

/// Removes the points whose mean distance to their K nearest neighbours is > mean + m·std,
/// reproducing pcl::StatisticalOutlierRemoval bit for bit: per-point mean of sqrt(double(d²))
/// over the sorted neighbours, stored as float; mean and *sample* std (n - 1) from double sums
/// of those floats and of their float squares; kept indices therefore equal PCL's except,
/// possibly, for points whose score is within float rounding of the threshold when two
/// neighbours tie in distance at the K-th place. Parallel (TBB) on a k-d tree (nanoflann).
/// `detail` names K and the threshold. Throws ConfigError on invalid params; InputError on an
/// empty cloud, a non-finite point, a cloud of K points or fewer, or when every point would be
/// removed.
FilterResult RemoveStatisticalOutliers(const PointCloud& cloud,
                                       const StatisticalOutlierParams& params = {});

}  // namespace pipewall
