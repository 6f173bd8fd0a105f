#pragma once

#include <Eigen/Core>
#include <cstddef>

#include "pipewall/recon/marching_cubes.h"
#include "pipewall/recon/mesh_cleanup.h"
#include "pipewall/recon/normals.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of ReconstructSurface, the generic (no pipe, no walls) path: any single-view scan,
/// e.g. a range image or a depth frame. Unit-agnostic: every length is either relative to the
/// RIMLS mean point spacing s or a sensor position in the cloud's own unit, so metre and
/// millimetre data behave the same.
struct SurfaceReconstructionParams {
    /// PCA neighbourhood `k`. `unsure_threshold` applies to |n · u| with u the unit direction from
    /// the point to the viewpoint: grazing normals below it take their sign from confident
    /// neighbours instead of from the viewpoint.
    NormalParams normals;
    /// Sensor position in the cloud's frame. Normals are flipped to face it, n · (v − p) >= 0 (as
    /// PCL's flipNormalTowardsViewpoint, MeshLab's viewpoint flip). Range images and depth frames
    /// are usually stored in the sensor frame, hence the origin.
    Eigen::Vector3f viewpoint = Eigen::Vector3f::Zero();
    /// The RIMLS field; all its lengths are already relative to the local spacing.
    RimlsParams rimls;
    /// Marching-cubes cell edge in units of s, > 0.
    double cell_size_spacing = 1.5;
    /// Block size, corner validity rule and projection of the extractor; its `grid_resolution` and
    /// `cell_size` are replaced by `cell_size_spacing` × s.
    MarchingCubesParams marching_cubes;
    /// Trimming, in units of the local spacing a_j of sample j (its nearest-neighbour distance
    /// averaged over its normals.k nearest samples: the local version of s): a marching-cubes
    /// vertex farther than this from its nearest sample j is dropped with its triangles. RIMLS
    /// extrapolates the tangent plane up to its support radius, so without it the surface grows a
    /// skirt of up to ~6 s past every boundary of the data and across depth discontinuities.
    /// >= 0; 0 keeps every vertex.
    double trim_distance_spacing = 2.0;
    /// Component removal (after trimming). Unlike CleanMesh's own absolute mm² threshold,
    /// `min_component_area` is read here in units of s² (the default 25 = a patch of 5 × 5
    /// spacings) and multiplied by s² before CleanMesh runs.
    MeshCleanupParams cleanup;

    /// Throws ConfigError (`recon.surface: <what>, got <value>`, or the nested struct's message)
    /// naming the first field out of range.
    void Validate() const;
};

/// Output of ReconstructSurface.
struct SurfaceReconstruction {
    /// Triangles wound counter-clockwise seen from the viewpoint's side of the surface.
    TriangleMesh mesh;
    /// The orientation: `flipped` counts normals reversed to face the viewpoint or a neighbour.
    NormalsReport normals;
    /// The extraction, before trimming and cleanup.
    MarchingCubesReport mc;
    /// Triangles dropped by the trimming (before CleanMesh).
    std::size_t trimmed_triangles = 0;
    /// The component removal after trimming (its area threshold already in the cloud's unit²).
    MeshCleanupReport cleanup;
    /// s: mean distance from a point to its nearest other point, in the cloud's unit.
    double mean_spacing = 0.0;
};

/// Reconstructs a surface from an unoriented point cloud without any pipe model: PCA normals of
/// the k nearest neighbours oriented toward `params.viewpoint`, a RIMLS field, the sparse marching
/// cubes at `cell_size_spacing` × s, trimming of vertices far from the data and removal of small
/// detached components. Normals already in `cloud` are ignored. Deterministic whatever the thread
/// count. Throws ConfigError on bad params, InputError when the cloud has too few points for the
/// field (fewer than max(3, rimls.min_neighbors)) or a non-finite coordinate.
SurfaceReconstruction ReconstructSurface(const PointCloud& cloud,
                                         const SurfaceReconstructionParams& params = {});

}  // namespace pipewall
