#pragma once

#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/filters/filter_chain.h"
#include "pipewall/frame/pipe_frame.h"
#include "pipewall/map/hole_filling.h"
#include "pipewall/map/thickness_map.h"
#include "pipewall/map/coverage.h"
#include "pipewall/map/metal_loss.h"
#include "pipewall/octree/octree_ray_caster.h"
#include "pipewall/recon/wall_reconstruction.h"

namespace pipewall {

/// The (x, θ) grid of the output map. NaN fields are derived from the data (paper §4.2): x_min
/// and x_max from the walls' axial extent, dx = half the voxel-grid leaf (0.5 mm without one),
/// dtheta_deg such that r_outer·Δθ = dx. x_min and x_max bound the dx-wide slices (GridCovering);
/// the map's MapGrid::x_start is the first slice's centre.
struct MapConfig {
    double x_min = std::numeric_limits<double>::quiet_NaN();    ///< mm
    double x_max = std::numeric_limits<double>::quiet_NaN();    ///< mm, > x_min
    double dx = std::numeric_limits<double>::quiet_NaN();       ///< mm, > 0
    double dtheta_deg = std::numeric_limits<double>::quiet_NaN();  ///< degrees, (0, 90]
    /// A run whose map measures less than this share of its pixels (after the coverage mask,
    /// before hole filling) fails instead of writing a near-empty map, [0, 1].
    double min_coverage = 0.5;

    void Validate() const;  ///< throws ConfigError naming `map.<key>`
};

/// How the thickness is measured along the rays.
enum class MeasureMode {
    kEmbree,  ///< exact intersections with the wall meshes (Embree BVH)
    kOctree,  ///< the paper's PCL octree voxel casting (first/last voxel of the wall clusters)
    kBoth,    ///< both on the same rays; thickness.exr is Embree's, plus the octree map and the
              ///< octree − Embree difference map with its statistics
};

/// Which cloud the octree voxelises.
enum class OctreeCloud {
    kUpsampled,  ///< the upsampled cloud (UpsampleWall on each wall, the paper's §3)
    kFiltered,   ///< the filtered scan points (scan inputs only)
};

struct MeasurementConfig {
    MeasureMode mode = MeasureMode::kEmbree;
    /// Octree voxel resolution v, mm, > 0 (paper: 3.0 → 0.6).
    double voxel_resolution = 1.0;
    OctreeCloud octree_cloud = OctreeCloud::kUpsampled;
    /// Where the octree places a wall inside its voxel (OctreeRayCaster): "voxel_centre", the
    /// paper's rule, or "surface", from the voxel's points (their normals where the cloud has
    /// them: the upsampled cloud, or a filtered scan read with normals).
    OctreeHit octree_hit = OctreeHit::kVoxelCentre;
    /// Also measure the normal (minimum) thickness of every pixel against the outer mesh
    /// (needs the walls as two meshes).
    bool normal_thickness = true;
    /// Scan inputs: estimate each pixel's σ from the points around its hits.
    bool sigma = true;
};

/// The coverage mask of a map made from scan points: a ray hit counts only where a scan point of
/// the same wall lies near it, because the reconstructed surface overshoots the data.
struct CoverageConfig {
    bool enabled = true;
    /// `point_spacing` is set from the reconstruction at run time (each wall's mean spacing).
    CoverageParams params;
};

struct HoleFillConfig {
    bool enabled = true;
    HoleFillParams params;
};

struct OutputConfig {
    bool png = true;     ///< write thickness.png
    bool meshes = true;  ///< write the wall meshes used
    /// The written wall meshes are decimated within this bound, mm, >= 0 (0 = written in full):
    /// every point of a full mesh lies within it of the written one and every point of the
    /// written one within it of the full mesh (DecimateWithinTolerance). The map is always
    /// measured on the full meshes.
    double mesh_tolerance = 0.0;
    /// Scan inputs: also write each wall's filtered, oriented points (inner_points.ply,
    /// outer_points.ply with normals), e.g. to feed another reconstruction tool the same input.
    bool wall_points = false;
    /// Scan inputs: upsample the walls (`upsampling`) and write the points with their normals
    /// (upsampled_points.ply: the inner wall's points, then the outer wall's). Upsampling runs
    /// only when this or the octree over the upsampled cloud asks for it.
    bool upsampled_points = false;
    /// Write report.html: the scan's self-contained report (maps, histogram, pits, river bottom,
    /// statistics, provenance, config).
    bool report = true;
};

/// What a run may use. Before its expensive stages a run estimates the map's pixels, the marching
/// cubes' corners and vertices and its peak memory from the points, and refuses (ConfigError
/// naming the key to change and the estimate) when that exceeds the limit.
struct LimitsConfig {
    /// Memory the run may plan for, GiB (> 0); NaN (JSON null) = 80 % of the machine's
    /// physical memory (MemoryLimitBytes).
    double memory_gib = std::numeric_limits<double>::quiet_NaN();
};

/// The whole run, every field with its default; the JSON keys equal the field names.
struct PipelineConfig {
    /// The input's units (`input.units`, auto by default).
    UnitsParams input;
    /// How the input is brought into the pipe frame (fitted by default); every later stage,
    /// the filters' boxes and the map's x range included, works in the pipe frame, mm.
    FrameParams frame;
    /// Applied in order to a point-cloud input (paper §2.2–2.3), in the pipe frame; ignored for
    /// mesh inputs.
    std::vector<FilterStage> filters = DefaultFilters();
    ReconstructionParams reconstruction;
    /// The dense point set on each wall's RIMLS surface (output.upsampled_points, the octree's
    /// upsampled cloud). Without a spacing or R, the octree's cloud is upsampled at
    /// OctreeCloudSpacing(measurement.voxel_resolution) instead of by `factor`.
    UpsamplingParams upsampling;
    CoverageConfig coverage;
    MeasurementConfig measurement;
    MapConfig map;
    HoleFillConfig hole_filling;
    /// Pits, river bottom and block maxima of the final map (pits.csv, pits.json,
    /// river_bottom.csv, block_maxima.csv).
    MetalLossParams metal_loss;
    OutputConfig output;
    LimitsConfig limits;

    /// Voxel grid (1.2 mm, the top of the paper's 0.8–1.2 mm) and radius outliers with their
    /// radius derived from the point resolution (statistical outliers only when configured).
    static std::vector<FilterStage> DefaultFilters();

    void Validate() const;
};

/// Reads a pipeline JSON file (empty path = all defaults) and applies `overrides`, each
/// `dotted.key=value` (value parsed as JSON, else taken as a string). Unknown keys, wrong types and
/// out-of-range values throw ConfigError naming the file and the key.
PipelineConfig LoadPipelineConfig(const std::string& path, const std::vector<std::string>& overrides);

/// The fully defaulted config as JSON text (what `summary.json` records).
std::string PipelineConfigJson(const PipelineConfig& config);

/// The config's identity: 16 hex digits of a stable hash (FNV-1a) of PipelineConfigJson, the
/// `config_hash` of summary.json and the map's header.
std::string PipelineConfigHash(const PipelineConfig& config);

/// Called with a stage name and its completed fraction in [0, 1].
using ProgressCallback = std::function<void(const std::string& stage, double fraction)>;

/// Called with a warning the run carries on after (e.g. a unit conversion).
using WarningCallback = std::function<void(const std::string& warning)>;

struct RunOptions {
    /// One point cloud or mesh holding both walls, or two (bore then outside) point clouds or
    /// meshes.
    std::vector<std::string> inputs;
    std::string output_dir;
    ProgressCallback progress;  ///< may be empty
    WarningCallback warn;       ///< may be empty
};

/// A run's size, estimated before its expensive stages (summary.json `scale_estimate`); the
/// figures of the stages not reached yet are 0.
struct ScaleEstimate {
    double limit_bytes = 0.0;     ///< limits.memory_gib resolved, bytes
    double input_points = 0.0;    ///< points read (0 for meshes)
    double map_pixels = 0.0;      ///< n_x × n_theta
    double surface_points = 0.0;  ///< filtered points reaching the reconstruction
    double cell_size = 0.0;       ///< marching-cubes cell, mm
    double mc_corners = 0.0;      ///< field evaluations of the marching cubes of both walls
    double vertices = 0.0;        ///< mesh vertices of both walls
    /// Triangles output.mesh_tolerance decimates (both walls; 0 when the meshes are not decimated)
    double decimated_triangles = 0.0;
    double peak_bytes = 0.0;      ///< the largest of the stages' memory estimates
};

/// The walls of a run before any ray is cast: read from meshes, or reconstructed from a scan.
struct PreparedWalls {
    /// The first input file, named in errors.
    std::string source;
    bool from_points = false;
    /// The walls came as two files (bore, outside) rather than told apart by the run.
    bool walls_given = false;
    /// The pipe frame the inputs were brought into; meshes and points below are in it.
    PipeFrame frame;
    /// Warnings raised while preparing (also passed to the callback).
    std::vector<std::string> warnings;
    /// Inner and outer wall (two meshes given, or reconstructed from a scan).
    TriangleMesh inner;
    TriangleMesh outer;
    /// One mesh holding both walls (a single mesh given); then `inner` and `outer` are empty.
    TriangleMesh both;
    /// Scan inputs only: points read, the filtered cloud, what each filter did, and the
    /// reconstruction (its meshes moved into `inner` / `outer`; its wall points and reports kept).
    std::size_t input_points = 0;
    bool input_has_normals = false;
    PointCloud filtered;
    std::vector<FilterStageReport> filter_stages;
    /// The frame stage: its time and the scan points it removed beyond the walls' ends.
    double frame_seconds = 0.0;
    std::size_t removed_beyond_ends = 0;
    WallReconstruction reconstruction;
    double read_seconds = 0.0;
    double reconstruction_seconds = 0.0;
    /// What the run was estimated to need, so far (map and reconstruction checked).
    ScaleEstimate scale;
};

/// Reads `inputs` (one point cloud or mesh with both walls, or the bore and the outside as two
/// point clouds or two meshes), brings them into the pipe frame (`config.frame`, `config.input`)
/// and, for point clouds, runs the filters and the wall reconstruction. Errors name the input
/// file; a scan that is not a measurable pipe is refused with the reason.
PreparedWalls PrepareWalls(const PipelineConfig& config, const std::vector<std::string>& inputs,
                           const ProgressCallback& progress = {},
                           const WarningCallback& warn = {});

/// The box both walls share; its x range is the axial range a map of them covers by default.
/// Reconstructed meshes overshoot the data by about a support radius, so a scan's range comes
/// from its wall points. Invalid (min > max) when the walls do not overlap.
Aabb WallAxialBounds(const PreparedWalls& walls);

/// The map grid `config.map` gives for these walls, deriving what it leaves open (see MapConfig).
/// Throws InputError naming the input when the walls are not a pipe around the x axis in mm.
MapGrid ResolveMapGrid(const PipelineConfig& config, const PreparedWalls& walls);

struct RunReport {
    std::string map_path;
    std::string png_path;  ///< empty when not written
    std::string summary_path;
    std::string report_path;  ///< output.report: report.html
    std::vector<std::string> mesh_paths;
    std::vector<std::string> point_paths;  ///< output.wall_points, output.upsampled_points
    MapStats before_filling;
    MapStats after_filling;
    PipeFrame frame;
    std::vector<std::string> warnings;
};

/// Runs inputs → walls → Embree casting → map → hole filling and writes into `output_dir`:
/// thickness.exr, thickness.png, summary.json and the wall meshes. Outputs appear all together
/// or not at all. Throws pipewall::Error subclasses naming the input or key on bad input.
RunReport RunPipeline(const PipelineConfig& config, const RunOptions& options);

}  // namespace pipewall
