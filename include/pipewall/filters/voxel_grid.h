#pragma once

#include "pipewall/filters/filter_result.h"
#include "pipewall/types.h"

namespace pipewall {

/// Voxel-grid downsampling of paper §2.2 ("filters.voxelgrid").
struct VoxelGridParams {
    /// Edge of the cubic voxels, mm (> 0). The paper uses 0.8–1.2 mm; the default is its top
    /// (each centroid averages more raw points: benchmarks/results/tuning.md).
    double leaf_size = 1.2;

    /// Throws ConfigError `filters.voxelgrid: leaf_size must be > 0, got -2` style messages.
    void Validate() const;
};

/// Replaces the points of every occupied voxel by their centroid (Rusu & Cousins 2011), with the
/// normals averaged and renormalised when the input has normals (a voxel whose normals cancel
/// gets a zero normal).
///
/// Voxel (i, j, k) of a point is floor(p * (1.0f / leaf_size)) evaluated in float, exactly as
/// pcl::VoxelGrid computes it, so both assign every point to the same voxel; output voxels are in
/// PCL's order too (ascending z index, then y, then x). Unlike PCL, voxel keys are 64-bit, so a
/// tiny leaf on a wide cloud is downsampled rather than returned unfiltered; only a grid with
/// more than 2^63 cells is refused (InputError). Centroids are accumulated in double (PCL sums
/// in float), so they can differ from PCL's by PCL's float rounding error.
/// `kept_indices` is empty. Throws ConfigError on invalid params, InputError on an empty cloud or
/// a non-finite point.
FilterResult VoxelDownsample(const PointCloud& cloud, const VoxelGridParams& params = {});

}  // namespace pipewall
