#include "pipewall/pipeline/pipeline.h"

#include <tbb/task_group.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <utility>

#include "core/format.h"
#include "core/timing.h"
#include "json/report_json.h"
#include "pipeline/detail/json_config.h"
#include "pipeline/detail/scale_guard.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/io/file_hash.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/map/compare.h"
#include "pipewall/map/coverage.h"
#include "pipewall/map/hole_filling.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/map/metal_loss.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/measure/normal_thickness.h"
#include "pipewall/measure/thickness.h"
#include "pipewall/memory_limit.h"
#include "pipewall/octree/octree_ray_caster.h"
#include "pipewall/provenance.h"
#include "pipewall/recon/mesh_cleanup.h"
#include "pipewall/recon/mesh_decimation.h"
#include "pipewall/recon/uncertainty.h"
#include "pipewall/report/html_report.h"
#include "pipewall/units.h"
#include "pipewall/version.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

// FNV-1a: stable across compilers and runs, unlike std::hash, so the hash in a map's header
// identifies the config that made it.
std::string TextHash(const std::string& text) {
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : text) {
        h ^= c;
        h *= 1099511628211ull;
    }
    char buffer[17];
    std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
    return buffer;
}

// Undefined figures (no finite pixel, no noise estimate) are null in the summary.
json NumberOrNull(double v) { return std::isfinite(v) ? json(v) : json(nullptr); }

json StatsJson(const MapStats& s) {
    return {{"pixels", s.pixels},
            {"finite", s.finite},
            {"coverage", s.coverage},
            {"min", NumberOrNull(s.min)},
            {"mean", NumberOrNull(s.mean)},
            {"max", NumberOrNull(s.max)},
            {"hole_count", s.hole_count}};
}

// A wall mesh's size and shape: boundary_loops counts its holes (plus its two open ends) as the
// half-edge structure sees them; non_manifold_triangles, those it cannot hold.
json MeshTopologyJson(const TriangleMesh& mesh) {
    const auto start = Clock::now();
    const MeshTopology topology = AnalyzeTopology(mesh);
    return {{"seconds", detail::SecondsSince(start)},
            {"vertices", mesh.vertices.size()},
            {"triangles", mesh.triangles.size()},
            {"components", topology.components},
            {"boundary_loops", topology.boundary_loops},
            {"boundary_edges", topology.boundary_edges},
            {"non_manifold_edges", topology.non_manifold_edges},
            {"non_manifold_triangles", topology.non_manifold_triangles}};
}

json ProvenanceCountsJson(const PixelProvenance& counts) {
    return {{PixelSourceName(PixelSource::kMeasured), counts.measured},
            {PixelSourceName(PixelSource::kHoleFilled), counts.hole_filled},
            {PixelSourceName(PixelSource::kNoData), counts.no_data},
            {PixelSourceName(PixelSource::kOutsideCoverage), counts.outside_coverage}};
}

// How far the radial thickness, which a ray reads, exceeds the shortest way through the wall.
json NormalThicknessJson(const ThicknessMap& map) {
    double min = std::numeric_limits<double>::infinity(), max_excess = 0.0, sum_excess = 0.0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < map.normal_thickness.size(); ++k) {
        const double normal = map.normal_thickness[k];
        if (!std::isfinite(normal)) continue;
        min = std::min(min, normal);
        const double excess = map.thickness[k] - normal;
        max_excess = std::max(max_excess, excess);
        sum_excess += excess;
        ++n;
    }
    if (n == 0) return {{"pixels", 0}};
    return {{"pixels", n},
            {"min", min},
            {"mean_radial_minus_normal", sum_excess / n},
            {"max_radial_minus_normal", max_excess}};
}

json MetalLossSummaryJson(const MetalLossReport& report) {
    json j = {{"nominal", report.nominal},
              {"nominal_estimated", report.nominal_estimated},
              {"threshold", report.threshold},
              {"pits", report.pits.size()}};
    if (!report.pits.empty()) {
        const Pit& deepest = report.pits.front();
        j["deepest_pit"] = {{"id", deepest.id},
                            {"x", deepest.x},
                            {"theta_deg", deepest.theta_deg},
                            {"max_depth", deepest.max_depth},
                            {"min_remaining", deepest.min_remaining},
                            {"area", deepest.area},
                            {"volume", deepest.volume},
                            {"side", LossSideName(deepest.side)}};
    }
    return j;
}

Aabb CommonAxialBounds(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
    const Aabb inner = BoundsOf(a);
    const Aabb outer = BoundsOf(b);
    Aabb common;
    common.min = inner.min.cwiseMax(outer.min);
    common.max = inner.max.cwiseMin(outer.max);
    return common;
}

// Paper §4.2 ties the map step to the voxel resolution: Δx = v / 2.
double DefaultMapStep(const PipelineConfig& config, bool from_points) {
    if (from_points) {
        for (const auto& stage : config.filters) {
            if (const auto* voxel = std::get_if<VoxelGridParams>(&stage.params)) {
                return voxel->leaf_size / 2;
            }
        }
    }
    return 0.5;
}

// Every file a run may write: those this run does not write are an earlier run's and go.
constexpr const char* kRunOutputNames[] = {
    "thickness.exr",    "thickness.png",          "summary.json",          "normal_thickness.png",
    "radial_minus_normal.png", "sigma.png",       "pits.csv",              "pits.json",
    "river_bottom.csv", "block_maxima.csv",       "thickness_octree.exr",  "octree_minus_embree.exr",
    "octree_minus_embree.png", "walls.ply",       "inner_wall.ply",        "outer_wall.ply",
    "inner_points.ply", "outer_points.ply", "upsampled_points.ply", "report.html"};

// Water mains are tens of mm across and more; a radius of a few mm means metres were given for
// millimetres, or the pipe axis is not the x axis.
constexpr double kMinPlausibleRadius = 10.0;

// Below this fraction of rays measuring both walls the input is not a pipe seen from its axis.
constexpr double kMinMeasuredFraction = 0.01;

const char* KindName(GeometryKind kind) {
    return kind == GeometryKind::kPointCloud ? "point cloud" : "mesh";
}

// Both files of a bore + outside pair, for errors about the pair.
std::string InputNames(const std::vector<std::string>& inputs) {
    std::string names;
    for (const std::string& input : inputs) names += (names.empty() ? "" : " + ") + input;
    return names;
}

// Errors of the stages name the stage; the user also needs to know which file it was.
template <typename Function>
auto NamingInput(const std::string& source, Function&& function) {
    try {
        return function();
    } catch (const InputError& e) {
        throw InputError(source + ": " + e.what());
    }
}

json WallJson(const WallReconstructionReport& r) {
    const MarchingCubesReport& mc = r.marching_cubes;
    return {{"points", r.points},
            {"sheet", {{"removed", r.sheet.removed}, {"cell_size", r.sheet.cell_size},
                       {"seconds", r.sheet.seconds}}},
            {"normals", {{"flipped", r.normals.flipped}, {"unsure", r.normals.unsure},
                         {"propagated", r.normals.propagated}, {"unresolved", r.normals.unresolved},
                         {"off_surface_removed", r.normals.off_surface},
                         {"seconds", r.normals_seconds}}},
            {"mean_spacing", r.mean_spacing},
            {"mean_h", r.mean_h},
            {"marching_cubes", {{"cell_size", mc.cell_size}, {"active_blocks", mc.active_blocks},
                                {"total_blocks", mc.total_blocks}, {"evaluated_corners", mc.evaluated_corners},
                                {"vertices", mc.vertices}, {"triangles", mc.triangles},
                                {"projection_failures", mc.projection_failures},
                                {"seconds", mc.seconds}}},
            {"cleanup", {{"components_before", r.cleanup.components_before},
                         {"components_after", r.cleanup.components_after},
                         {"removed_component_faces", r.cleanup.removed_component_faces}}}};
}

json UpsamplingReportJson(const UpsamplingReport& r) {
    return {{"spacing", r.spacing},
            {"dtheta_deg", r.dtheta_deg},
            {"spacing_from", r.spacing_from},
            {"points_in", r.points_in},
            {"lattice_nodes", r.lattice_nodes},
            {"seeds", r.seeds},
            {"uncovered", r.uncovered},
            {"projection_failures", r.projection_failures},
            {"refined", r.refined},
            {"points_out", r.points_out},
            {"factor", r.factor()},
            {"seconds", r.seconds}};
}

// Both walls' upsampling: points in and out, the factor, and each wall's report.
json UpsamplingJson(const UpsamplingReport& inner, const UpsamplingReport& outer) {
    const std::size_t in = inner.points_in + outer.points_in;
    const std::size_t out = inner.points_out + outer.points_out;
    return {{"points_in", in},
            {"points_out", out},
            {"factor", in > 0 ? static_cast<double>(out) / in : 0.0},
            {"seconds", inner.seconds + outer.seconds},
            {"inner_wall", UpsamplingReportJson(inner)},
            {"outer_wall", UpsamplingReportJson(outer)}};
}

json ReconstructionJson(const WallReconstruction& r, double seconds) {
    return {{"stage", "reconstruction"},
            {"seconds", seconds},
            {"classify", {{"inner", r.labels_summary.inner_count}, {"outer", r.labels_summary.outer_count},
                          {"unknown", r.labels_summary.unknown_count}, {"seconds", r.classify_seconds}}},
            {"inner_wall", WallJson(r.inner_report)},
            {"outer_wall", WallJson(r.outer_report)}};
}

json InputJson(const PreparedWalls& walls, const std::vector<std::string>& inputs) {
    if (walls.from_points) {
        return {{"kind", walls.walls_given ? "bore and outside point clouds" : "point cloud"},
                {"files", inputs}, {"points", walls.input_points},
                {"has_normals", walls.input_has_normals}};
    }
    if (!walls.both.empty()) {
        return {{"kind", "mesh with both walls"}, {"files", inputs},
                {"vertices", walls.both.vertices.size()}, {"triangles", walls.both.triangles.size()}};
    }
    return {{"kind", "inner and outer meshes"}, {"files", inputs},
            {"inner_triangles", walls.inner.triangles.size()},
            {"outer_triangles", walls.outer.triangles.size()}};
}

json PreparationStagesJson(const PreparedWalls& walls) {
    json stages = json::array();
    stages.push_back({{"stage", "read"}, {"seconds", walls.read_seconds}});
    stages.push_back({{"stage", "frame"},
                      {"seconds", walls.frame_seconds},
                      {"removed_beyond_ends", walls.removed_beyond_ends}});
    for (const auto& f : walls.filter_stages) {
        stages.push_back({{"stage", f.type}, {"seconds", f.seconds}, {"points_in", f.points_in},
                          {"points_out", f.points_out}, {"detail", f.detail}});
    }
    if (walls.from_points) {
        json recon = ReconstructionJson(walls.reconstruction, walls.reconstruction_seconds);
        // Its seconds are part of the reconstruction's: it ran while each wall's field existed.
        recon["upsampling"] = walls.reconstruction.upsampled
                                  ? UpsamplingJson(walls.reconstruction.inner_report.upsampling,
                                                   walls.reconstruction.outer_report.upsampling)
                                  : json(nullptr);
        stages.push_back(std::move(recon));
    }
    return stages;
}

json MatrixJson(const Eigen::Matrix4d& m) {
    json rows = json::array();
    for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
    return rows;
}

std::string MatrixText(const Eigen::Matrix4d& m) {
    std::string text;
    char number[32];
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) {
            std::snprintf(number, sizeof number, "%.17g", m(r, c));
            text += (text.empty() ? "" : " ") + std::string(number);
        }
    return text;
}

json VectorJson(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

const char* FrameModeName(FrameMode mode) {
    switch (mode) {
        case FrameMode::kIdentity:
            return "identity";
        case FrameMode::kMatrix:
            return "matrix";
        case FrameMode::kAuto:
            break;
    }
    return "auto";
}

std::string FrameDescription(const PipeFrame& frame) {
    return std::string("pipe frame (axis = x, theta = atan2(z, y), mm) from the input by frame.mode = ") +
           FrameModeName(frame.mode) + ", input units " + UnitName(frame.units) +
           "; frame_to_pipe maps input coordinates to it, row-major 4x4";
}

json FrameJson(const PipeFrame& frame) {
    const double mm = MillimetresPer(frame.units);
    json j = {{"mode", FrameModeName(frame.mode)},
              {"units", UnitName(frame.units)},
              {"units_reason", frame.units_reason},
              {"to_pipe", MatrixJson(frame.to_pipe)},
              {"to_input", MatrixJson(frame.to_input)},
              {"tilt_deg", frame.tilt_deg},
              {"offset_mm", frame.offset},
              {"outputs", "the map, meshes and wall points are in the pipe frame (mm); to_input "
                          "maps them back to the input's coordinates and units"}};
    if (frame.fit) {
        const CylinderFit& f = *frame.fit;
        j["fit"] = {{"axis_point", VectorJson(f.axis_point)},
                    {"axis_direction", VectorJson(f.axis_direction)},
                    {"inner_radius_mm", f.inner_radius * mm},
                    {"outer_radius_mm", f.outer_radius * mm},
                    {"ovality", f.ovality},
                    {"residual_sigma_mm", f.residual_sigma * mm},
                    {"residual_rms_mm", f.residual_rms * mm},
                    {"inlier_fraction", f.inlier_fraction},
                    {"angular_coverage", f.angular_coverage},
                    {"bend_mm", f.bend * mm},
                    {"axial_start_mm", f.axial_start * mm},
                    {"axial_end_mm", f.axial_end * mm},
                    {"points", f.points},
                    {"note", "axis_point and axis_direction in input coordinates and units"}};
    }
    if (frame.wall_axis_angle_deg) {
        j["wall_axes"] = {{"angle_deg", *frame.wall_axis_angle_deg},
                          {"offset_mm", *frame.wall_axis_offset}};
    }
    return j;
}

struct Measured {
    ThicknessMap map;
    json stage;
};

json MeasureStageJson(const std::string& name, double seconds, const MeasureReport& r) {
    return {{"stage", name},
            {"seconds", seconds},
            {"rays", r.rays},
            {"rays_two_hits", r.rays_two_hits},
            {"rays_one_hit", r.rays_one_hit},
            {"rays_no_hit", r.rays_no_hit},
            {"rays_extra_hits", r.rays_extra_hits},
            {"rays_per_second", r.rays_per_second}};
}

Measured MeasureWithEmbree(const PreparedWalls& walls, const MapGrid& grid) {
    const auto start = Clock::now();
    const auto caster = walls.both.empty() ? MakeEmbreeRayCaster(walls.inner, walls.outer)
                                           : MakeEmbreeRayCaster(walls.both);
    MeasureReport report;
    Measured m;
    m.map = MeasureThickness(*caster, grid, &report);
    m.stage = MeasureStageJson("measure.embree", detail::SecondsSince(start), report);
    return m;
}

// The upsampling a run needs: none unless its points are written or the octree casts into them;
// for the octree, its own density rule where nothing sets the spacing.
std::optional<UpsamplingParams> RunUpsampling(const PipelineConfig& config) {
    const bool octree = config.measurement.mode != MeasureMode::kEmbree &&
                        config.measurement.octree_cloud == OctreeCloud::kUpsampled;
    if (!octree && !config.output.upsampled_points) return std::nullopt;
    UpsamplingParams params = config.upsampling;
    if (octree && std::isnan(params.spacing) && params.grid_resolution == 0) {
        params.spacing = OctreeCloudSpacing(config.measurement.voxel_resolution);
    }
    return params;
}

void Append(PointCloud& to, const PointCloud& from) {
    to.points.insert(to.points.end(), from.points.begin(), from.points.end());
    to.normals.insert(to.normals.end(), from.normals.begin(), from.normals.end());
}

// Paper §4: PCL octree voxels over the filtered scan or the upsampled cloud (paper §3). A scan's
// walls were upsampled by their RIMLS fields; given meshes are the surface, sampled as they are.
Measured MeasureOctreeMap(const PipelineConfig& config, const PreparedWalls& walls,
                           const MapGrid& grid) {
    const auto start = Clock::now();
    PointCloud cloud;
    json upsampling = nullptr;
    if (config.measurement.octree_cloud == OctreeCloud::kFiltered) {
        if (!walls.from_points) {
            throw ConfigError("measurement.octree_cloud: \"filtered\" needs a point-cloud input, got "
                              "meshes (" + walls.source + ")");
        }
        cloud = walls.filtered;  // with the scan's normals, if it had any (OctreeHit::kSurface)
    } else if (walls.from_points) {
        Append(cloud, walls.reconstruction.inner_upsampled);
        Append(cloud, walls.reconstruction.outer_upsampled);
    } else {
        const UpsamplingParams params = *RunUpsampling(config);
        const auto dense = NamingInput(walls.source, [&] {
            return UpsampleMeshWalls(walls.inner, walls.outer, walls.both, params);
        });
        for (const UpsampledWall& wall : dense) Append(cloud, wall.points);
        upsampling = UpsamplingJson(dense[0].report, dense[1].report);
    }
    const MeasurementConfig& measurement = config.measurement;
    OctreeParams params;
    params.voxel_resolution = measurement.voxel_resolution;
    params.hit = measurement.octree_hit;
    OctreeMeasurement octree = MeasureWithOctree(cloud, grid, params);
    // The run's octree time includes assembling (and for meshes upsampling) its cloud.
    const double seconds = detail::SecondsSince(start);
    octree.report.seconds = seconds;
    octree.report.rays_per_second = seconds > 0 ? octree.report.rays / seconds : 0.0;
    Measured m;
    m.map = std::move(octree.map);
    m.stage = MeasureStageJson("measure.octree", seconds, octree.report);
    m.stage["voxel_resolution"] = measurement.voxel_resolution;
    m.stage["cloud"] =
        measurement.octree_cloud == OctreeCloud::kFiltered ? "filtered" : "upsampled";
    m.stage["cloud_points"] = cloud.size();
    m.stage["hit"] = measurement.octree_hit == OctreeHit::kSurface ? "surface" : "voxel_centre";
    if (!upsampling.is_null()) m.stage["upsampling"] = upsampling;
    m.stage.update(detail::OctreeStatsToJson(octree.stats));
    return m;
}

// Where and when a run happened, and what exactly it read: `input_hashes` maps each input file
// to its FileContentHash.
json ProvenanceJson(const json& input_hashes, std::chrono::system_clock::time_point start) {
    return {{"host", HostName()},
            {"started", UtcTimestamp(start)},
            {"finished", UtcTimestamp(std::chrono::system_clock::now())},
            {"input_hashes", input_hashes}};
}

}  // namespace

std::string PipelineConfigHash(const PipelineConfig& config) {
    return TextHash(PipelineConfigJson(config));
}

void MapConfig::Validate() const {
    if (!std::isnan(dx) && !(dx > 0)) throw ConfigError("map.dx: must be > 0, got " + std::to_string(dx));
    if (!std::isnan(dtheta_deg) && !(dtheta_deg > 0 && dtheta_deg <= 90)) {
        throw ConfigError("map.dtheta_deg: must be in (0, 90], got " + std::to_string(dtheta_deg));
    }
    if (!(min_coverage >= 0.0 && min_coverage <= 1.0)) {
        throw ConfigError("map.min_coverage: must be in [0, 1], got " + std::to_string(min_coverage));
    }
    if (!std::isnan(x_min) && !std::isnan(x_max) && !(x_max > x_min)) {
        throw ConfigError("map.x_max: must be > map.x_min (" + std::to_string(x_min) + "), got " +
                          std::to_string(x_max));
    }
}

std::vector<FilterStage> PipelineConfig::DefaultFilters() {
    // The voxel grid's default leaf, 1.2 mm: on the reconstruction issue's 2M-point synth pipe the
    // thickness RMSE is 0.020 mm against 0.026 mm at 1.0 mm (benchmarks/results/tuning.md).
    // No statistical outlier removal by default: its threshold is global, so it takes the
    // sparse wall points beside a hole or a pipe end first, even at m = 12 (on a held-out synth
    // pipe the sliver between a hole and the end lost its points: 32 pixels unmeasured). Gross
    // outliers go to ROR, debris to the frame's end crop, the wall classification and the sheet
    // filter (benchmarks/results/tuning.md). `filters.sor` is there for the paper's chain.
    return {MakeFilterStage(VoxelGridParams{}), MakeFilterStage(RadiusOutlierParams{})};
}

void PipelineConfig::Validate() const {
    for (const auto& stage : filters) stage.Validate();
    reconstruction.Validate();
    upsampling.Validate();
    CoverageParams coverage_check = coverage.params;
    coverage_check.point_spacing = 1.0;  // the real spacing is known only after reconstruction
    try {
        coverage_check.Validate();
    } catch (const ConfigError& e) {
        throw ConfigError(std::string("coverage: ") + e.what());
    }
    if (!(measurement.voxel_resolution > 0) || !std::isfinite(measurement.voxel_resolution)) {
        throw ConfigError("measurement.voxel_resolution: must be > 0, got " +
                          std::to_string(measurement.voxel_resolution));
    }
    map.Validate();
    if (!(output.mesh_tolerance >= 0.0 && std::isfinite(output.mesh_tolerance))) {
        throw ConfigError("output.mesh_tolerance: must be a finite number >= 0, got " +
                          detail::FormatNumber(output.mesh_tolerance));
    }
    if (!std::isnan(limits.memory_gib) && !(limits.memory_gib > 0 && std::isfinite(limits.memory_gib))) {
        throw ConfigError("limits.memory_gib: must be > 0 or null, got " +
                          std::to_string(limits.memory_gib));
    }
    input.Validate();
    frame.Validate();
    hole_filling.params.Validate();
    metal_loss.Validate();
}

namespace {

// The inputs as read, before the pipe frame: scans, or meshes held in PreparedWalls.
struct ReadInputs {
    std::vector<PlacedPointCloud> clouds;
    std::vector<TriangleMesh*> meshes;  ///< walls.both, or walls.inner and walls.outer
    std::vector<Eigen::Vector3d> mesh_origins;
};

// Which wall input i of `count` holds: one input holds both, two are the bore and the outside.
Wall WallOfInput(std::size_t count, std::size_t i) {
    return count == 1 ? Wall::kUnknown : i == 0 ? Wall::kInner : Wall::kOuter;
}

ReadInputs ReadWallInputs(const std::vector<std::string>& inputs, PreparedWalls& walls) {
    std::vector<GeometryKind> kinds;
    for (const std::string& input : inputs) kinds.push_back(ProbeGeometryKind(input));
    if (kinds.size() == 2 && kinds[0] != kinds[1]) {
        throw ConfigError("run: " + inputs[0] + " is a " + KindName(kinds[0]) + " and " + inputs[1] +
                          " a " + KindName(kinds[1]) + ": give two point clouds or two meshes");
    }
    walls.from_points = kinds[0] == GeometryKind::kPointCloud;
    walls.walls_given = inputs.size() == 2;
    ReadInputs read;
    const auto read_mesh = [&](const std::string& input, TriangleMesh& into) {
        PlacedMesh placed = ReadPlacedMesh(input);
        into = std::move(placed.mesh);
        read.meshes.push_back(&into);
        read.mesh_origins.push_back(placed.origin);
    };
    if (walls.from_points) {
        for (const std::string& input : inputs) {
            read.clouds.push_back(ReadPlacedPointCloud(input));
            walls.input_points += read.clouds.back().cloud.size();
            walls.input_has_normals = read.clouds.back().cloud.has_normals();
        }
    } else if (inputs.size() == 1) {
        read_mesh(inputs[0], walls.both);
    } else {
        read_mesh(inputs[0], walls.inner);
        read_mesh(inputs[1], walls.outer);
    }
    return read;
}

// Fits (or takes) the pipe frame and moves every point and vertex into it; scan points beyond the
// walls' ends go.
void BringIntoPipeFrame(const PipelineConfig& config, const std::vector<std::string>& inputs,
                        const WarningCallback& warn, ReadInputs& read, PreparedWalls& walls) {
    std::vector<FrameInput> frame_inputs;
    for (std::size_t i = 0; i < read.clouds.size(); ++i) {
        frame_inputs.push_back({&read.clouds[i].cloud.points, read.clouds[i].origin,
                                WallOfInput(inputs.size(), i)});
    }
    for (std::size_t i = 0; i < read.meshes.size(); ++i) {
        frame_inputs.push_back(
            {&read.meshes[i]->vertices, read.mesh_origins[i], WallOfInput(inputs.size(), i), true});
    }
    walls.frame = NamingInput(InputNames(inputs), [&] {
        return FitPipeFrame(frame_inputs, config.frame, config.input);
    });
    for (const std::string& warning : walls.frame.warnings) {
        walls.warnings.push_back(InputNames(inputs) + ": " + warning);
        if (warn) warn(walls.warnings.back());
    }
    for (std::size_t i = 0; i < read.clouds.size(); ++i) {
        PointCloud& cloud = read.clouds[i].cloud;
        cloud.points = ToPipeFrame(std::move(cloud.points), read.clouds[i].origin, walls.frame);
        if (cloud.has_normals()) cloud.normals = NormalsToPipeFrame(cloud.normals, walls.frame);
        walls.removed_beyond_ends += RemoveBeyondEnds(cloud, walls.frame, config.frame.end_margin,
                                                      WallOfInput(inputs.size(), i));
    }
    for (std::size_t i = 0; i < read.meshes.size(); ++i) {
        read.meshes[i]->vertices =
            ToPipeFrame(std::move(read.meshes[i]->vertices), read.mesh_origins[i], walls.frame);
    }
}

// The map and the meshes are sized by the settings; both are estimated here, before the
// filters, the reconstruction and the rays, so that a run too large for the machine stops
// in seconds with the estimate rather than after minutes with an out-of-memory kill.
void CheckInputScale(const PipelineConfig& config, const ReadInputs& read, PreparedWalls& walls) {
    std::vector<const std::vector<Eigen::Vector3f>*> placed;
    for (const auto& cloud : read.clouds) placed.push_back(&cloud.cloud.points);
    for (const TriangleMesh* mesh : read.meshes) placed.push_back(&mesh->vertices);
    walls.scale.limit_bytes = MemoryLimitBytes(config.limits.memory_gib);
    walls.scale.input_points = static_cast<double>(walls.input_points);
    for (const TriangleMesh* mesh : read.meshes) walls.scale.vertices += double(mesh->vertices.size());
    if (detail::Decimates(config)) {
        for (const TriangleMesh* mesh : read.meshes) {
            walls.scale.decimated_triangles += double(mesh->triangles.size());
        }
    }
    detail::CheckMapScale(config, detail::MeasureExtent(placed),
                          DefaultMapStep(config, walls.from_points), walls.scale);
}

// Each scan through the filter chain; the read clouds are released as they are filtered.
std::vector<PointCloud> FilterScans(const PipelineConfig& config,
                                    const std::vector<std::string>& inputs, ReadInputs& read,
                                    PreparedWalls& walls) {
    std::vector<PointCloud> filtered;
    for (std::size_t i = 0; i < read.clouds.size(); ++i) {
        FilterChainResult result = NamingInput(inputs[i], [&] {
            return RunFilterChain(read.clouds[i].cloud, config.filters);
        });
        read.clouds[i].cloud = PointCloud{};
        for (FilterStageReport& stage : result.stages) {
            if (walls.walls_given) stage.type += i == 0 ? " (bore)" : " (outside)";
            walls.filter_stages.push_back(std::move(stage));
        }
        filtered.push_back(std::move(result.cloud));
    }
    return filtered;
}

// The wall meshes of filtered scans: told apart from one scan, or given as the bore and outside.
void ReconstructScanWalls(const PipelineConfig& config, const std::vector<std::string>& inputs,
                          const ProgressCallback& progress, std::vector<PointCloud> filtered,
                          PreparedWalls& walls) {
    std::vector<const std::vector<Eigen::Vector3f>*> surfaces;
    for (const PointCloud& wall : filtered) surfaces.push_back(&wall.points);
    detail::CheckReconstructionScale(config, detail::MeasureExtent(surfaces), walls.scale);
    const auto start = Clock::now();
    const std::optional<UpsamplingParams> upsampling = RunUpsampling(config);
    const UpsamplingParams* upsample = upsampling ? &*upsampling : nullptr;
    if (walls.walls_given) {
        for (const PointCloud& wall : filtered) {
            walls.filtered.points.insert(walls.filtered.points.end(), wall.points.begin(),
                                         wall.points.end());
        }
        walls.reconstruction = NamingInput(InputNames(inputs), [&] {
            return ReconstructGivenWalls(std::move(filtered[0]), std::move(filtered[1]),
                                         config.reconstruction, progress, upsample);
        });
    } else {
        walls.filtered = std::move(filtered[0]);
        walls.reconstruction = NamingInput(walls.source, [&] {
            return ReconstructWalls(walls.filtered, config.reconstruction, progress, upsample);
        });
    }
    walls.reconstruction_seconds = detail::SecondsSince(start);
    walls.inner = std::move(walls.reconstruction.inner);
    walls.outer = std::move(walls.reconstruction.outer);
}

}  // namespace

PreparedWalls PrepareWalls(const PipelineConfig& config, const std::vector<std::string>& inputs,
                           const ProgressCallback& progress, const WarningCallback& warn) {
    config.Validate();
    if (inputs.empty() || inputs.size() > 2) {
        throw ConfigError("run: expects one point cloud or mesh holding both walls, or two "
                          "(the bore, then the outside), got " + std::to_string(inputs.size()) +
                          " inputs");
    }
    const auto report = [&](const char* stage, double fraction) {
        if (progress) progress(stage, fraction);
    };
    PreparedWalls walls;
    walls.source = inputs.front();
    auto start = Clock::now();
    report("read", 0.0);
    ReadInputs read = ReadWallInputs(inputs, walls);
    walls.read_seconds = detail::SecondsSince(start);

    report("frame", 0.0);
    start = Clock::now();
    BringIntoPipeFrame(config, inputs, warn, read, walls);
    walls.frame_seconds = detail::SecondsSince(start);
    report("frame", 1.0);
    CheckInputScale(config, read, walls);
    if (!walls.from_points) return walls;

    report("filters", 0.0);
    std::vector<PointCloud> filtered = FilterScans(config, inputs, read, walls);
    report("filters", 1.0);
    ReconstructScanWalls(config, inputs, progress, std::move(filtered), walls);
    return walls;
}

Aabb WallAxialBounds(const PreparedWalls& walls) {
    const WallReconstruction& r = walls.reconstruction;
    if (walls.from_points && !r.inner_points.empty() && !r.outer_points.empty()) {
        return CommonAxialBounds(r.inner_points.points, r.outer_points.points);
    }
    if (!walls.both.empty()) return BoundsOf(walls.both.vertices);
    return CommonAxialBounds(walls.inner.vertices, walls.outer.vertices);
}

MapGrid ResolveMapGrid(const PipelineConfig& config, const PreparedWalls& walls) {
    const MapConfig& map = config.map;
    const Aabb bounds = WallAxialBounds(walls);
    if (!bounds.valid()) {
        throw InputError(walls.source + ": the walls do not overlap along the pipe axis (x)");
    }
    const double x_min = std::isnan(map.x_min) ? bounds.min.x() : map.x_min;
    const double x_max = std::isnan(map.x_max) ? bounds.max.x() : map.x_max;
    const double dx = std::isnan(map.dx) ? DefaultMapStep(config, walls.from_points) : map.dx;
    const double r_outer = MedianRadius(walls.both.empty() ? walls.outer : walls.both);
    if (!(r_outer >= kMinPlausibleRadius)) {
        throw InputError(walls.source + ": not a pipe in the expected frame and units: the walls' "
                         "median distance from the x axis is " + std::to_string(r_outer) +
                         " mm (expected >= " + std::to_string(kMinPlausibleRadius) +
                         " mm); pipewall needs millimetres with the pipe axis on x");
    }
    // Paper §4.2: Δx and the outer arc step r_outer·Δθ are equal.
    const double dtheta_deg =
        std::isnan(map.dtheta_deg) ? dx / r_outer * 180.0 / M_PI : map.dtheta_deg;
    return GridCovering(x_min, x_max, dx, dtheta_deg);
}

namespace {

// What a run has measured and derived, step by step, before anything is written.
struct RunResults {
    std::optional<Measured> embree, octree;
    json stages;
    json coverage, sigma, hole_filling, metal_loss_summary;
    bool normal_thickness = false;
    std::optional<MapComparison> octree_vs_embree;  ///< measured pixels only, before hole filling
    MapStats before_filling, after_filling;
    std::optional<MetalLossReport> metal_loss;

    bool both_modes() const { return embree && octree; }
    ThicknessMap& map() { return embree ? embree->map : octree->map; }
};

void ReportProgress(const RunOptions& options, const std::string& stage, double fraction) {
    if (options.progress) options.progress(stage, fraction);
}

// Casts with Embree, the octree or both; the first is the run's map.
void Measure(const PipelineConfig& config, const PreparedWalls& walls, const MapGrid& grid,
             const RunOptions& options, RunResults& r) {
    ReportProgress(options, "measure", 0.0);
    const MeasureMode mode = config.measurement.mode;
    if (mode != MeasureMode::kOctree) r.embree = MeasureWithEmbree(walls, grid);
    if (mode != MeasureMode::kEmbree) r.octree = MeasureOctreeMap(config, walls, grid);
    ReportProgress(options, "measure", 1.0);
    r.stages.push_back(r.embree ? r.embree->stage : r.octree->stage);
    if (r.both_modes()) r.stages.push_back(r.octree->stage);
    const MapStats measured = ComputeMapStats(r.map());
    if (measured.coverage < kMinMeasuredFraction) {
        throw InputError(walls.source + ": not a pipe seen from the x axis: only " +
                         std::to_string(measured.finite) + " of " + std::to_string(measured.pixels) +
                         " radial rays met an inner and then an outer wall; is the pipe axis the "
                         "x axis?");
    }
}

// Removes pixels no scan point of a wall lies near, and marks every pixel's source.
void MaskUncovered(const PipelineConfig& config, const PreparedWalls& walls, RunResults& r) {
    ThicknessMap& map = r.map();
    std::vector<std::uint8_t> measured_before_coverage(map.grid.size());
    for (std::size_t k = 0; k < map.grid.size(); ++k)
        measured_before_coverage[k] = std::isfinite(map.thickness[k]);
    const bool enabled = walls.from_points && config.coverage.enabled;
    r.coverage = {{"enabled", enabled}};
    if (enabled) {
        const auto start = Clock::now();
        CoverageParams coverage = config.coverage.params;
        coverage.point_spacing = std::max(walls.reconstruction.inner_report.mean_spacing,
                                          walls.reconstruction.outer_report.mean_spacing);
        const auto mask = [&](ThicknessMap& target) {
            return MaskUncoveredPixels(target, walls.reconstruction.inner_points,
                                       walls.reconstruction.outer_points, coverage);
        };
        const CoverageMaskReport masked = mask(map);
        if (r.both_modes()) mask(r.octree->map);
        r.coverage.update({{"max_distance", masked.max_distance},
                           {"checked", masked.checked},
                           {"masked", masked.masked},
                           {"kept_small_gaps", masked.kept_small_gaps},
                           {"inner_uncovered", masked.inner_uncovered},
                           {"outer_uncovered", masked.outer_uncovered}});
        r.stages.push_back(
            {{"stage", "coverage"}, {"seconds", detail::SecondsSince(start)}, {"masked", masked.masked}});
    }
    map.provenance.assign(map.grid.size(), static_cast<std::uint8_t>(PixelSource::kNoData));
    for (std::size_t k = 0; k < map.grid.size(); ++k) {
        if (std::isfinite(map.thickness[k])) {
            map.provenance[k] = static_cast<std::uint8_t>(PixelSource::kMeasured);
        } else if (measured_before_coverage[k]) {
            map.provenance[k] = static_cast<std::uint8_t>(PixelSource::kOutsideCoverage);
        }
    }
}

void EstimateSigma(const PipelineConfig& config, const PreparedWalls& walls, RunResults& r) {
    const bool enabled = walls.from_points && config.measurement.sigma;
    r.sigma = {{"enabled", enabled}};
    if (!enabled) return;
    const auto start = Clock::now();
    const double filter_scale = config.reconstruction.rimls.filter_scale;
    UncertaintyParams params;
    params.inner_support_radius = filter_scale * walls.reconstruction.inner_report.mean_h;
    params.outer_support_radius = filter_scale * walls.reconstruction.outer_report.mean_h;
    const UncertaintyReport sigma = EstimateThicknessSigma(
        r.map(), walls.reconstruction.inner_points, walls.reconstruction.outer_points, params);
    r.sigma.update({{"inner_noise", NumberOrNull(sigma.inner_noise)},
                    {"outer_noise", NumberOrNull(sigma.outer_noise)},
                    {"median_sigma_measured", NumberOrNull(sigma.median_sigma)},
                    {"pixels", sigma.pixels}});
    r.stages.push_back({{"stage", "sigma"}, {"seconds", detail::SecondsSince(start)}});
}

void MeasureNormalThickness(const PipelineConfig& config, const PreparedWalls& walls,
                            const RunOptions& options, RunResults& r) {
    r.normal_thickness = config.measurement.normal_thickness && walls.both.empty();
    if (!r.normal_thickness) return;
    const auto start = Clock::now();
    ReportProgress(options, "normal thickness", 0.0);
    r.map().normal_thickness = NormalThickness(r.map(), walls.outer);
    ReportProgress(options, "normal thickness", 1.0);
    r.stages.push_back({{"stage", "normal_thickness"}, {"seconds", detail::SecondsSince(start)}});
}

// Refuses a map that measures too little, then fills its small holes.
void FillMapHoles(const PipelineConfig& config, const RunOptions& options, RunResults& r) {
    ThicknessMap& map = r.map();
    r.before_filling = ComputeMapStats(map);
    const MapStats& before = r.before_filling;
    if (before.coverage < config.map.min_coverage) {
        throw InputError(InputNames(options.inputs) + ": the map measures only " +
                         std::to_string(before.finite) + " of its " + std::to_string(before.pixels) +
                         " pixels (" + std::to_string(100.0 * before.coverage) +
                         " %, below map.min_coverage = " + std::to_string(config.map.min_coverage) +
                         "); lower map.min_coverage to accept so partial a map");
    }
    r.hole_filling = {{"enabled", config.hole_filling.enabled}};
    if (config.hole_filling.enabled) {
        const auto start = Clock::now();
        const HoleFillReport fill = FillHoles(map, config.hole_filling.params);
        r.hole_filling.update({{"holes_total", fill.holes_total},
                               {"holes_filled", fill.holes_filled},
                               {"pixels_filled", fill.pixels_filled},
                               {"iterations", fill.iterations}});
        r.stages.push_back({{"stage", "hole_filling"}, {"seconds", detail::SecondsSince(start)}});
    }
    r.after_filling = ComputeMapStats(map);
    for (std::size_t k = 0; k < map.grid.size(); ++k)
        if (map.filled[k]) map.provenance[k] = static_cast<std::uint8_t>(PixelSource::kHoleFilled);
}

void AnalyseMetalLossOfMap(const PipelineConfig& config, RunResults& r) {
    r.metal_loss_summary = {{"enabled", config.metal_loss.enabled}};
    if (!config.metal_loss.enabled) return;
    const auto start = Clock::now();
    r.metal_loss = AnalyseMetalLoss(r.map(), config.metal_loss);
    r.metal_loss_summary.update(MetalLossSummaryJson(*r.metal_loss));
    r.stages.push_back({{"stage", "metal_loss"}, {"seconds", detail::SecondsSince(start)}});
}

// The header attributes that make a map traceable: units, mode, frame, config and version.
void StampMetadata(const std::string& config_json, const PreparedWalls& walls, RunResults& r) {
    auto& metadata = r.map().metadata;
    metadata["units"] = "mm";
    if (!metadata.count("mode")) metadata["mode"] = "";
    if (r.both_modes()) {
        r.octree->map.metadata = metadata;
        r.octree->map.metadata["mode"] = "octree";
        r.octree_vs_embree->difference.metadata = metadata;
        r.octree_vs_embree->difference.metadata["mode"] = "octree - embree";
    }
    metadata["frame"] = FrameDescription(walls.frame);
    metadata["frame_to_pipe"] = MatrixText(walls.frame.to_pipe);
    metadata["frame_to_input"] = MatrixText(walls.frame.to_input);
    metadata["frame_units"] = UnitName(walls.frame.units);
    metadata["frame_tilt_deg"] = std::to_string(walls.frame.tilt_deg);
    metadata["frame_offset_mm"] = std::to_string(walls.frame.offset);
    if (walls.frame.fit) {
        metadata["frame_fit_residual_mm"] =
            std::to_string(walls.frame.fit->residual_sigma * MillimetresPer(walls.frame.units));
    }
    metadata["config_hash"] = TextHash(config_json);
    metadata["version"] = kVersion;
}

// The writes of the output stage, run side by side on TBB's threads into one transaction.
// PLplot draws one figure at a time (its current stream and error handler are process globals,
// so PlotStream holds a process-wide lock), and a thread waiting for that lock would leave its
// core idle: every PLplot figure is drawn, one after another, on the thread that calls Wait(),
// while the other writes (EXR, meshes, points, tables, the mesh topology, the input hash) run as
// tasks beside them. A failure cancels the tasks not yet started; Wait() returns once the running
// ones have finished and rethrows the first failure, whose message names its file, and the
// transaction then removes every temporary.
class OutputWriters {
   public:
    using Writer = std::function<void(const std::string& temporary_path)>;

    explicit OutputWriters(OutputTransaction& outputs) : outputs_(outputs) {}

    void Run(std::function<void()> work) { tasks_.run(std::move(work)); }
    void Stage(std::string path, Writer write) {
        Run([this, path = std::move(path), write = std::move(write)] {
            outputs_.Stage(path, write);
        });
    }
    void StageText(std::string path, std::function<std::string()> content) {
        Run([this, path = std::move(path), content = std::move(content)] {
            outputs_.StageText(path, content());
        });
    }
    /// Work that draws with PLplot; it runs in Wait(), after the plotting queued before it.
    void RunPlotting(std::function<void()> work) { plotting_.push_back(std::move(work)); }
    void StagePlot(std::string path, Writer write) {
        RunPlotting([this, path = std::move(path), write = std::move(write)] {
            outputs_.Stage(path, write);
        });
    }

    void Wait() {
        tasks_.run_and_wait([this] {
            for (const auto& work : plotting_) work();
        });
    }

   private:
    OutputTransaction& outputs_;
    std::vector<std::function<void()>> plotting_;
    tbb::task_group tasks_;  // last: destroyed (which waits for running tasks) before the rest
};

// thickness.exr and the map's PNG figures.
void StageMapImages(const PipelineConfig& config, const PreparedWalls& walls, const fs::path& out,
                    RunResults& r, OutputWriters& writers, RunReport& report) {
    const ThicknessMap& map = r.map();
    writers.Stage(report.map_path, [&map](const std::string& tmp) { WriteThicknessExr(tmp, map); });
    if (!config.output.png) return;
    report.png_path = (out / "thickness.png").string();
    writers.StagePlot(report.png_path, [&map](const std::string& tmp) {
        WriteMapPng(tmp, map.grid, map.thickness, map.filled, MapImageOptions{});
    });
    if (r.normal_thickness) {
        writers.StagePlot((out / "normal_thickness.png").string(), [&map](const std::string& tmp) {
            MapImageOptions options;
            options.label = "normal thickness [mm]";
            WriteMapPng(tmp, map.grid, map.normal_thickness, {}, options);
        });
        writers.StagePlot((out / "radial_minus_normal.png").string(),
                          [&map](const std::string& tmp) {
                              std::vector<float> difference(map.grid.size());
                              for (std::size_t k = 0; k < difference.size(); ++k)
                                  difference[k] = map.thickness[k] - map.normal_thickness[k];
                              MapImageOptions options;
                              options.label = "radial - normal [mm]";
                              options.value_min = 0.0;
                              WriteMapPng(tmp, map.grid, difference, {}, options);
                          });
    }
    if (walls.from_points && config.measurement.sigma) {
        writers.StagePlot((out / "sigma.png").string(), [&map](const std::string& tmp) {
            MapImageOptions options;
            options.label = "sigma [mm]";
            options.value_min = 0.0;
            WriteMapPng(tmp, map.grid, map.sigma, map.filled, options);
        });
    }
}

// pits, river bottom and block maxima; their paths for the summary, null when not analysed.
json StageMetalLoss(const RunResults& r, const fs::path& out, OutputWriters& writers) {
    if (!r.metal_loss) return nullptr;
    const MetalLossReport& loss = *r.metal_loss;
    const std::string pits_csv = (out / "pits.csv").string(), pits_json = (out / "pits.json").string();
    const std::string river = (out / "river_bottom.csv").string();
    const std::string blocks = (out / "block_maxima.csv").string();
    writers.StageText(pits_csv, [&loss] { return PitTableCsv(loss); });
    writers.StageText(pits_json, [&loss] { return PitTableJson(loss); });
    writers.StageText(river, [&loss] { return RiverBottomCsv(loss); });
    writers.StageText(blocks, [&loss] { return BlockMaximaCsv(loss); });
    return {{"pits_csv", pits_csv}, {"pits_json", pits_json}, {"river_bottom", river},
            {"block_maxima", blocks}};
}

// The octree's map and its difference from Embree's; the comparison for the summary, null when
// only one mode ran.
json StageOctreeComparison(const PipelineConfig& config, const MapGrid& grid, const fs::path& out,
                           const RunResults& r, OutputWriters& writers) {
    if (!r.both_modes()) return nullptr;
    const MapComparison& comparison = *r.octree_vs_embree;
    const ThicknessMap& octree = r.octree->map;
    const std::string octree_path = (out / "thickness_octree.exr").string();
    const std::string difference_path = (out / "octree_minus_embree.exr").string();
    writers.Stage(octree_path,
                  [&octree](const std::string& tmp) { WriteThicknessExr(tmp, octree); });
    writers.Stage(difference_path, [&comparison](const std::string& tmp) {
        WriteThicknessExr(tmp, comparison.difference);
    });
    if (config.output.png) {
        writers.StagePlot((out / "octree_minus_embree.png").string(),
                          [&grid, &comparison](const std::string& tmp) {
                              MapImageOptions options;
                              options.diverging = true;
                              options.label = "octree - embree [mm]";
                              const double range = DifferenceColourRange(comparison.stats);
                              if (range > 0.0) {
                                  options.value_min = -range;
                                  options.value_max = range;
                              }
                              WriteMapPng(tmp, grid, comparison.difference.thickness, {}, options);
                          });
    }
    json summary = detail::CompareStatsToJson(comparison.stats, "embree", "octree");
    summary["thickness_octree"] = octree_path;
    summary["difference"] = difference_path;
    return summary;
}

json DecimationJson(const MeshDecimationReport& r) {
    return {{"tolerance", r.tolerance},
            {"triangles_in", r.triangles_in},
            {"triangles_out", r.triangles_out},
            {"vertices_in", r.vertices_in},
            {"vertices_out", r.vertices_out},
            {"kept_non_manifold_triangles", r.kept_non_manifold_triangles},
            {"seconds", r.seconds}};
}

// The wall meshes (output.meshes, decimated within output.mesh_tolerance) and points
// (output.wall_points, output.upsampled_points). Each wall mesh is one task: its topology and its
// decimation (one core each) for the summary, which land in `wall_meshes` (name, entry), and its
// file.
void StageWallGeometry(const PipelineConfig& config, const PreparedWalls& walls,
                       const fs::path& out, OutputWriters& writers, RunReport& report,
                       std::vector<std::pair<std::string, json>>& wall_meshes) {
    std::vector<std::pair<std::string, const TriangleMesh*>> meshes;
    if (!walls.both.empty()) {
        meshes = {{"walls", &walls.both}};
    } else {
        meshes = {{"inner_wall", &walls.inner}, {"outer_wall", &walls.outer}};
    }
    wall_meshes.resize(meshes.size());
    for (std::size_t i = 0; i < meshes.size(); ++i) {
        const auto [name, mesh] = meshes[i];
        wall_meshes[i].first = name;
        std::string path;
        if (config.output.meshes) {
            path = (out / (name + ".ply")).string();
            report.mesh_paths.push_back(path);
        }
        json& entry = wall_meshes[i].second;
        writers.Run([&config, &writers, &entry, mesh = mesh, path] {
            entry = MeshTopologyJson(*mesh);
            if (path.empty()) return;
            if (!detail::Decimates(config)) {
                writers.Stage(path, [mesh](const std::string& tmp) { WriteMesh(tmp, *mesh); });
                return;
            }
            auto decimated = std::make_shared<const MeshDecimationResult>(
                DecimateWithinTolerance(*mesh, config.output.mesh_tolerance));
            entry["decimation"] = DecimationJson(decimated->report);
            writers.Stage(path,
                          [decimated](const std::string& tmp) { WriteMesh(tmp, decimated->mesh); });
        });
    }
    const auto stage_points = [&](const std::string& name, OutputWriters::Writer write) {
        const std::string path = (out / name).string();
        writers.Stage(path, std::move(write));
        report.point_paths.push_back(path);
    };
    const WallReconstruction& reconstruction = walls.reconstruction;
    if (config.output.wall_points && walls.from_points) {
        stage_points("inner_points.ply", [&reconstruction](const std::string& tmp) {
            WritePointCloud(tmp, reconstruction.inner_points);
        });
        stage_points("outer_points.ply", [&reconstruction](const std::string& tmp) {
            WritePointCloud(tmp, reconstruction.outer_points);
        });
    }
    if (config.output.upsampled_points && walls.from_points) {
        stage_points("upsampled_points.ply", [&reconstruction](const std::string& tmp) {
            PointCloud upsampled = reconstruction.inner_upsampled;
            Append(upsampled, reconstruction.outer_upsampled);
            WritePointCloud(tmp, upsampled);
        });
    }
}

// Where a run's figures and outputs are recorded, besides the files themselves.
struct RunRecord {
    std::string config_json;
    MapGrid grid;
    ScaleEstimate scale;
    json metal_loss_outputs, octree_summary, input_hashes;
    std::vector<std::pair<std::string, json>> wall_meshes;  // (name, entry) in the summary's order
    std::optional<ReportFigures> report_figures;
    PixelProvenance pixel_sources;
    Clock::time_point started;
    std::chrono::system_clock::time_point started_wall;
};

json RunSummaryJson(const PreparedWalls& walls, const RunOptions& options, RunResults& r,
                    const RunRecord& record, const RunReport& report) {
    ThicknessMap& map = r.map();
    json wall_meshes = json::object();
    for (const auto& [name, entry] : record.wall_meshes) wall_meshes[name] = entry;
    return {
        {"pipewall_version", kVersion},
        {"input", InputJson(walls, options.inputs)},
        {"frame", FrameJson(walls.frame)},
        {"warnings", walls.warnings},
        {"config", json::parse(record.config_json)},
        {"config_hash", map.metadata["config_hash"]},
        {"grid", detail::MapGridToJson(record.grid)},
        {"scale_estimate", detail::ScaleEstimateJson(record.scale)},
        {"stages", r.stages},
        {"coverage", r.coverage},
        {"octree_vs_embree", record.octree_summary},
        {"hole_filling", r.hole_filling},
        {"sigma", r.sigma},
        {"provenance_pixels", ProvenanceCountsJson(record.pixel_sources)},
        {"normal_thickness", r.normal_thickness ? NormalThicknessJson(map) : json(nullptr)},
        {"metal_loss", r.metal_loss_summary},
        {"map_before_filling", StatsJson(r.before_filling)},
        {"map_after_filling", StatsJson(r.after_filling)},
        {"wall_meshes", wall_meshes},
        {"outputs",
         {{"thickness_map", report.map_path},
          {"thickness_png", report.png_path},
          {"metal_loss", record.metal_loss_outputs},
          {"meshes", report.mesh_paths},
          {"wall_points", report.point_paths}}},
        // All of the run but what follows the summary: the report page put together around it,
        // the summary's own write and the commit (milliseconds; see the "outputs" stage).
        {"seconds_total", detail::SecondsSince(record.started)},
        {"provenance", ProvenanceJson(record.input_hashes, record.started_wall)},
    };
}

// Writes every output into a staging area, side by side (OutputWriters), and moves them into
// place together. The summary and the report's page, which show what the other outputs found
// and how long they took, come last.
RunReport WriteRunOutputs(const PipelineConfig& config, const PreparedWalls& walls,
                          const RunOptions& options, RunResults& r, RunRecord& record) {
    const auto start = Clock::now();
    CreateOutputDirectory(options.output_dir);
    const fs::path out(options.output_dir);
    RunReport report;
    report.before_filling = r.before_filling;
    report.after_filling = r.after_filling;
    report.map_path = (out / "thickness.exr").string();
    report.summary_path = (out / "summary.json").string();

    OutputTransaction outputs;
    {
        OutputWriters writers(outputs);
        writers.Run([&] {
            record.input_hashes = json::object();
            for (const std::string& input : options.inputs) {
                record.input_hashes[input] = FileContentHash(input);
            }
        });
        StageMapImages(config, walls, out, r, writers, report);
        record.metal_loss_outputs = StageMetalLoss(r, out, writers);
        record.octree_summary = StageOctreeComparison(config, record.grid, out, r, writers);
        StageWallGeometry(config, walls, out, writers, report, record.wall_meshes);
        if (config.output.report) {
            writers.RunPlotting(
                [&] { record.report_figures = RenderReportFigures(r.map(), r.metal_loss); });
        }
        writers.Wait();
    }
    // What the summary cannot time: its own write, the report page's assembly around it and the
    // commit, which take milliseconds.
    r.stages.push_back({{"stage", "outputs"}, {"seconds", detail::SecondsSince(start)}});
    record.pixel_sources = CountPixelProvenance(r.map());
    json summary = RunSummaryJson(walls, options, r, record, report);
    if (config.output.report) {
        report.report_path = (out / "report.html").string();
        summary["outputs"]["report"] = report.report_path;
    }
    const std::string summary_text = summary.dump(2) + "\n";
    if (config.output.report) {
        ReportInputs page;
        page.title = fs::path(walls.source).filename().string();
        page.metal_loss = r.metal_loss;
        page.provenance = record.pixel_sources;
        page.summary_json = summary_text;
        page.config_json = record.config_json;
        outputs.StageText(report.report_path,
                          RenderHtmlReport(r.map(), page, *record.report_figures));
    }
    outputs.StageText(report.summary_path, summary_text);
    for (const char* name : kRunOutputNames) outputs.RemoveStale((out / name).string());
    outputs.Commit();
    report.frame = walls.frame;
    report.warnings = walls.warnings;
    return report;
}

}  // namespace

RunReport RunPipeline(const PipelineConfig& config, const RunOptions& options) {
    config.Validate();
    if (options.output_dir.empty()) throw ConfigError("run: an output directory is required");
    RunRecord record;
    record.started = Clock::now();
    record.started_wall = std::chrono::system_clock::now();
    const PreparedWalls walls = PrepareWalls(config, options.inputs, options.progress, options.warn);
    record.grid = ResolveMapGrid(config, walls);
    record.scale = walls.scale;
    detail::CheckMapGrid(config, record.grid, record.scale);

    RunResults r;
    r.stages = PreparationStagesJson(walls);
    Measure(config, walls, record.grid, options, r);
    MaskUncovered(config, walls, r);
    EstimateSigma(config, walls, r);
    MeasureNormalThickness(config, walls, options, r);
    if (r.both_modes()) r.octree_vs_embree = CompareMaps(r.embree->map, r.octree->map);
    FillMapHoles(config, options, r);
    AnalyseMetalLossOfMap(config, r);
    record.config_json = PipelineConfigJson(config);
    StampMetadata(record.config_json, walls, r);
    return WriteRunOutputs(config, walls, options, r, record);
}

}  // namespace pipewall
