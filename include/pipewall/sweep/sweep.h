#pragma once

#include <array>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/map/compare.h"
#include "pipewall/map/thickness_map.h"
#include "pipewall/octree/octree_ray_caster.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/plot/map_figure.h"
#include "pipewall/map/coverage.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/recon/upsampling.h"

namespace pipewall {

// The paper's comparison (§4–5, Figures 6–8 and 10): the octree caster run over a range of voxel
// resolutions v on the raw (filtered) cloud and on the upsampled cloud (UpsampleWall on each wall,
// at a density that follows v), with the exact Embree mesh map on the same grid as the reference and, for
// synthetic pipes, the analytic truth.

/// Which point cloud the octree is built over.
enum class SweepCloud {
    kRaw,        ///< the filtered scan (`PreparedWalls::filtered`), the paper's "Raw Laser Data"
    kUpsampled,  ///< UpsampleWall on each wall, the paper's "MC+RIMLS Upsampled" cloud
};

/// "raw" or "upsampled".
const char* SweepCloudName(SweepCloud cloud);

/// What the sweep runs and how its maps are sampled. The fields named as `pipewall sweep`'s flags
/// are its settings (sweep_settings.h); the others come from the pipeline config.
struct SweepParams {
    /// Voxel resolutions v, mm, each > 0 and distinct; run and plotted in the given order. The
    /// paper's values by default.
    std::vector<double> voxels = {3.0, 2.5, 2.0, 1.5, 1.2, 1.0, 0.8, 0.6};
    /// Fixed map steps (mm, degrees), given both or neither. Neither (NaN): the paper's coupling
    /// (§4.2), for each v the grid has Δx = v/2 and r_outer·Δθ = v/2 (NyquistGridForVoxel). Both
    /// (map_dx > 0, map_dtheta_deg in (0, 90]): every v uses this fixed grid.
    double map_dx = std::numeric_limits<double>::quiet_NaN();
    double map_dtheta_deg = std::numeric_limits<double>::quiet_NaN();
    /// Axial bounds of the maps' slices, mm; NaN = the walls' common axial extent (from the wall
    /// points of a scan, else from the meshes), as `pipewall run` derives it.
    double x_min = std::numeric_limits<double>::quiet_NaN();
    double x_max = std::numeric_limits<double>::quiet_NaN();
    /// Outer wall radius for the Nyquist angular step, mm; NaN = MedianRadius of the outer mesh
    /// (of the single mesh when the walls are one mesh), as `pipewall run` does.
    double outer_radius = std::numeric_limits<double>::quiet_NaN();
    /// Ground-truth thickness map (EXR written by `pipewall synth`), empty = none. It is resampled
    /// onto each sweep grid by ResampleMap; errors against it leave out its holes.
    std::string truth;
    /// Window of the Figure 10 mosaic: x range [min, max] (mm; NaN = the whole map) and θ range
    /// [min, max] (degrees, 0 <= min < max <= 360). Default θ: the paper's 0.7π–1.3π.
    std::array<double, 2> crop_x = {std::numeric_limits<double>::quiet_NaN(),
                                    std::numeric_limits<double>::quiet_NaN()};
    std::array<double, 2> crop_theta_deg = {126.0, 234.0};
    /// Scan inputs: mask the mesh map's pixels that no scan point of the same wall lies near
    /// (MaskUncoveredPixels, as `pipewall run` does), so the reference does not count the wall
    /// the reconstruction invents over holes. `coverage.point_spacing` 0 = the reconstruction's
    /// mean point spacing (the larger of the two walls').
    bool mask_mesh_coverage = true;
    CoverageParams coverage;
    /// The upsampled cloud (the pipeline's `upsampling` section). Without a spacing or
    /// grid_resolution each v gets a cloud of its own at OctreeCloudSpacing(v) = v/3, the density
    /// the octree needs (a coarser cloud leaves rays without data at fine v, a denser one only
    /// costs time); with one, every v shares that cloud. Given x_min / x_max narrow its window
    /// (one v past them, for the voxels at the map's ends).
    UpsamplingParams upsampling;
    /// The RIMLS settings the walls were reconstructed with. On scan inputs whose wall points
    /// carry normals, the sweep rebuilds each wall's field from them (the same field, as it is
    /// deterministic; the reconstruction's does not outlive it) and projects the upsampled cloud
    /// onto it as `pipewall run` does; otherwise the meshes are taken as the surface.
    RimlsParams rimls;
    /// Use TBB worker threads in the casters; results do not depend on it.
    bool parallel = true;

    /// Whether the grid follows v (no fixed map steps).
    bool NyquistGrid() const;

    /// Throws ConfigError (`sweep: <key> ..., got <value>`) on the first invalid field.
    void Validate() const;
};

/// The exact mesh map at one voxel resolution (it depends on v only through the grid).
struct SweepMeshRow {
    double voxel_resolution = 0.0;
    MapGrid grid;
    /// Finite fraction of the mesh thickness map (after the coverage mask on scan inputs).
    double coverage = 0.0;
    /// Mesh − truth (only when a truth map is given; else all zero with `pixels` = 0).
    CompareStats vs_truth;
    double cast_seconds = 0.0;
    /// The mesh map inside the mosaic window.
    MapPatch crop;
};

/// One octree run: voxel resolution × cloud.
struct SweepRow {
    double voxel_resolution = 0.0;
    SweepCloud cloud = SweepCloud::kRaw;
    /// Points the octree was built over.
    std::size_t cloud_points = 0;
    /// The upsampled cloud's lattice spacing, mm, and the time it took to make (shared between
    /// the v that use one cloud: counted at the first); 0 for the raw cloud.
    double upsampling_spacing = 0.0;
    double upsampling_seconds = 0.0;
    MapGrid grid;
    /// Octree size and ray classes (Figures 6–8).
    OctreeStats octree;
    /// Finite fraction of the octree thickness map.
    double coverage = 0.0;
    /// Octree − mesh over the pixels finite in both.
    CompareStats vs_mesh;
    /// Octree − truth (only with a truth map).
    CompareStats vs_truth;
    double build_seconds = 0.0;
    double cast_seconds = 0.0;
    double rays_per_second = 0.0;
    /// The octree map inside the mosaic window.
    MapPatch crop;
    /// The same octree and rays with the sub-voxel wall estimate (OctreeHit::kSurface; the
    /// figures above are the paper's voxel centres): the same voxels and ray classes, so only
    /// the map's coverage, its errors and the cast time (octree build included) are its own.
    double surface_coverage = 0.0;
    CompareStats surface_vs_mesh;
    CompareStats surface_vs_truth;
    double surface_seconds = 0.0;
};

/// Everything RunSweep measured.
struct SweepResult {
    SweepParams params;
    /// The walls' first input file.
    std::string source;
    /// Map x bounds (of the slices) and outer radius used, mm.
    double x_min = 0.0;
    double x_max = 0.0;
    double outer_radius = 0.0;
    /// Size of the raw cloud (0 for mesh inputs, which have no scan); the upsampled cloud's is
    /// per row (SweepRow::cloud_points).
    std::size_t raw_points = 0;
    /// Whether the upsampled clouds were projected onto rebuilt RIMLS fields (else onto the
    /// meshes; see SweepParams::rimls).
    bool upsampled_on_field = false;
    /// Total triangle area of the wall meshes, mm² (for the occupied-voxel reference of Figure 6).
    double mesh_area = 0.0;
    bool has_truth = false;
    /// Mosaic window used, mm and degrees.
    double crop_x_min = 0.0;
    double crop_x_max = 0.0;
    /// One mesh row per v, in params order.
    std::vector<SweepMeshRow> mesh;
    /// Octree rows in params order of v; per v the raw row (scan inputs only), then the upsampled.
    std::vector<SweepRow> rows;
};

/// Runs the sweep over `walls` (from PrepareWalls). For each v: the grid (see SweepParams), the
/// exact Embree map of the wall meshes on it (coverage-masked on scan inputs, see
/// `mask_mesh_coverage`), the upsampled cloud for v (see SweepParams::upsampling), and for each
/// cloud an OctreeRayCaster at v cast once on the same grid, mapped by MeasureThickness and
/// counted by ComputeOctreeStats, compared with the mesh map and the truth; then once more with
/// OctreeHit::kSurface (SweepRow::surface_*). The upsampled clouds carry their surface's normals;
/// the raw cloud carries the scan's own, if it had any (else the surface estimate is the mean
/// depth of a voxel's points). The raw cloud is
/// swept only when the walls came from a scan. `progress` (may be empty) gets stage "sweep" and
/// the fraction of casts done. Throws ConfigError for invalid params, InputError when the walls
/// have no mesh or do not overlap along x, IoError when the truth map cannot be read.
SweepResult RunSweep(const PreparedWalls& walls, const SweepParams& params,
                     const ProgressCallback& progress = {});

/// Where WriteSweepOutputs put its files.
struct SweepOutputs {
    std::string csv;
    std::string json;
    /// Every figure as .png, .svg and .pdf (in that order per figure).
    std::vector<std::string> figures;
};

/// Writes into `dir` (created if needed), all together or not at all:
/// - sweep.csv: one row per v × cloud (see the header line; empty cells for figures that do not
///   apply, e.g. truth errors without a truth map);
/// - fig6_occupied_voxels.png: leaf count vs v for both clouds, with the leaf count a fully
///   sampled wall surface of the mesh's area A would reach, (4/π)·A/v² (a plane of normal n
///   crosses (|n_x|+|n_y|+|n_z|)/v² voxels per unit area; a wall around the x axis averages 4/π),
///   and each cloud's point count, an upper bound on its occupied voxels;
/// - fig7_voxel2.png: Voxel[2] rays vs v, with the number of rays cast;
/// - fig8_zero_intersections.png: zero-intersection rays vs v (log y), with the rays cast;
/// - fig10_mosaic.png: the thickness maps inside the crop window, raw row (scan inputs), then
///   upsampled, then the Embree mesh reference, one column per v, on one colour scale (the 1st to
///   99th percentile of all panels' values);
/// - error_vs_v.png: RMSE vs v of the octree maps (voxel centres, and dashed the surface
///   estimate) and of the mesh map against the truth (without a truth map: of the octree maps
///   against the mesh map);
/// - sweep.json: parameters, sizes and every row.
/// Each figure is written as PNG and, beside it under the same name, as SVG and PDF for papers.
/// The x axis of every chart runs from coarse to fine v, as in the paper. Throws IoError naming
/// the directory or file on failure.
SweepOutputs WriteSweepOutputs(const SweepResult& result, const std::string& dir);

}  // namespace pipewall
