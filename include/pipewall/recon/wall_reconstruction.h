#pragma once

#include <cstddef>
#include <functional>
#include <limits>
#include <string>

#include "pipewall/recon/marching_cubes.h"
#include "pipewall/recon/mesh_cleanup.h"
#include "pipewall/recon/normals.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/recon/sheet_filter.h"
#include "pipewall/recon/upsampling.h"
#include "pipewall/recon/wall_points.h"
#include "pipewall/types.h"

namespace pipewall {

/// Everything that turns filtered scan points into the two wall meshes (paper §3).
struct ReconstructionParams {
    WallClassifyParams classify;
    /// Debris hovering near a wall, removed from each wall's points before its normals.
    SheetFilterParams sheet;
    NormalParams normals;
    RimlsParams rimls;
    /// Marching-cubes cell edge, mm. NaN = `cell_size_spacing` × the wall's mean point spacing.
    /// A positive `grid_resolution` takes precedence over both.
    double cell_size = std::numeric_limits<double>::quiet_NaN();
    /// Derived cell size in units of the mean point spacing, > 0. The extractor's vertices are
    /// projected onto the RIMLS surface and its corner rule keeps coarse cells closed, so the cell
    /// only has to resolve the surface's shape: 2 spacings cost a quarter of the vertices of 1 and
    /// measured no less accurate on synth pipes (benchmarks/results/tuning.md).
    double cell_size_spacing = 2.0;
    /// Cells along the largest side of each wall's bounding box (paper: 1800–2400); 0 = use the
    /// cell size instead.
    int grid_resolution = 0;
    /// Block size, corner validity rule and projection of the extractor; its own
    /// grid_resolution / cell_size are replaced by the fields above.
    MarchingCubesParams marching_cubes;
    MeshCleanupParams cleanup;

    /// Throws ConfigError naming `reconstruction.<key>`.
    void Validate() const;
};

/// One wall's share of the work.
struct WallReconstructionReport {
    std::size_t points = 0;
    SheetFilterReport sheet;
    NormalsReport normals;
    double mean_spacing = 0.0;  ///< mm, from the RIMLS field
    double mean_h = 0.0;        ///< mm
    MarchingCubesReport marching_cubes;
    MeshCleanupReport cleanup;
    /// Only when upsampling was asked for (WallReconstruction::upsampled).
    UpsamplingReport upsampling;
    double normals_seconds = 0.0;
    double field_seconds = 0.0;
};

/// The inner and outer wall meshes and the oriented points they came from.
struct WallReconstruction {
    /// Inner wall, triangles facing the axis; outer wall, facing away from it.
    TriangleMesh inner;
    TriangleMesh outer;
    /// The labelled, oriented scan points of each wall (coverage masks are taken from these).
    PointCloud inner_points;
    PointCloud outer_points;
    WallLabels labels_summary;  ///< counts only; `labels` is cleared
    WallReconstructionReport inner_report;
    WallReconstructionReport outer_report;
    double classify_seconds = 0.0;
    /// With upsampling asked for: each wall's points on its RIMLS surface (UpsampleWall), with
    /// normals; else empty and `upsampled` false.
    bool upsampled = false;
    PointCloud inner_upsampled;
    PointCloud outer_upsampled;

    /// Upsampled points per wall point of both walls (the paper's "upsampling factor"), 0 when
    /// not upsampled.
    double upsampling_factor() const {
        const double points = static_cast<double>(inner_points.size() + outer_points.size());
        return points > 0 ? (inner_upsampled.size() + outer_upsampled.size()) / points : 0.0;
    }
};

/// Called with a stage name ("classify", then "walls": both walls are reconstructed at once) and
/// its fraction done, from one thread at a time but not always the caller's.
using ReconstructionProgress = std::function<void(const std::string& stage, double fraction)>;

/// Splits `filtered` (pipe frame, mm) into the inner and outer wall by ClassifyWallPoints,
/// estimates and orients each wall's normals by the radial prior, fits a RIMLS field per wall,
/// extracts it with the sparse marching cubes and removes small detached components. The walls
/// are processed separately so that opposite-facing samples never share a support. With
/// `upsampling`, each wall is also upsampled (UpsampleWall) by the field its mesh came from.
/// Throws InputError when a wall ends up with too few points to reconstruct.
WallReconstruction ReconstructWalls(const PointCloud& filtered, const ReconstructionParams& params,
                                    const ReconstructionProgress& progress = {},
                                    const UpsamplingParams* upsampling = nullptr);

/// As ReconstructWalls for walls that were scanned apart (a bore file and an outside file): no
/// classification, each cloud is its wall (pipe frame, mm).
WallReconstruction ReconstructGivenWalls(PointCloud inner, PointCloud outer,
                                         const ReconstructionParams& params,
                                         const ReconstructionProgress& progress = {},
                                         const UpsamplingParams* upsampling = nullptr);

}  // namespace pipewall
