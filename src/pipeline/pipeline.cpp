#include "pipewall/pipeline/pipeline.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "pipeline/detail/json_config.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/io/mesh_io.h"
#include "pipewall/io/point_cloud_io.h"
#include "pipewall/recon/coverage.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/measure/thickness.h"
#include "pipewall/version.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
}

// FNV-1a: stable across compilers and runs, unlike std::hash, so the hash in a map's header
// identifies the config that made it.
std::string ConfigHash(const std::string& text) {
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : text) {
        h ^= c;
        h *= 1099511628211ull;
    }
    char buffer[17];
    std::snprintf(buffer, sizeof buffer, "%016llx", static_cast<unsigned long long>(h));
    return buffer;
}

json StatsJson(const MapStats& s) {
    const auto number = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
    return {{"pixels", s.pixels},       {"finite", s.finite},     {"coverage", s.coverage},
            {"min", number(s.min)},     {"mean", number(s.mean)}, {"max", number(s.max)},
            {"hole_count", s.hole_count}};
}

struct Walls {
    TriangleMesh inner;  // empty when both walls are in `both`
    TriangleMesh outer;
    TriangleMesh both;
    // Set when the walls were reconstructed from scan points: the map's axial range and its
    // coverage come from these, not from the meshes, which overshoot the data.
    const PointCloud* inner_points = nullptr;
    const PointCloud* outer_points = nullptr;
};

Aabb CommonAxialBounds(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
    const Aabb inner = BoundsOf(a);
    const Aabb outer = BoundsOf(b);
    Aabb common;
    common.min = inner.min.cwiseMax(outer.min);
    common.max = inner.max.cwiseMin(outer.max);
    return common;
}

Aabb WallBounds(const Walls& walls) {
    if (walls.inner_points) return CommonAxialBounds(walls.inner_points->points, walls.outer_points->points);
    if (!walls.both.empty()) return BoundsOf(walls.both.vertices);
    return CommonAxialBounds(walls.inner.vertices, walls.outer.vertices);
}

// Paper §4.2 ties the map step to the voxel resolution: Δx = v / 2.
double DefaultMapStep(const std::vector<FilterStage>& filters) {
    for (const auto& stage : filters) {
        if (const auto* voxel = std::get_if<VoxelGridParams>(&stage.params)) return voxel->leaf_size / 2;
    }
    return 0.5;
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

// Paper §4.2: Δx and the outer arc step r_outer·Δθ are equal.
constexpr double kMinPlausibleRadius = 10.0;

// Below this fraction of rays hitting both walls the input is not a pipe seen from its axis.
constexpr double kMinTwoWallFraction = 0.01;

MapGrid ResolveGrid(const MapConfig& map, const Walls& walls, double default_dx,
                    const std::string& source) {
    const Aabb bounds = WallBounds(walls);
    if (!bounds.valid()) throw InputError("map: the walls do not overlap along the pipe axis");
    const double x_start = std::isnan(map.x_start) ? bounds.min.x() : map.x_start;
    const double x_end = std::isnan(map.x_end) ? bounds.max.x() : map.x_end;
    const double dx = std::isnan(map.dx) ? default_dx : map.dx;
    double dtheta_deg = map.dtheta_deg;
    if (std::isnan(dtheta_deg)) {
        const double r_outer = MedianRadius(walls.both.empty() ? walls.outer : walls.both);
        // Water mains are tens of mm across and more; a radius of a few mm means metres were
        // given for millimetres, or the pipe axis is not the x axis.
        if (!(r_outer >= kMinPlausibleRadius)) {
            throw InputError(source + ": not a pipe in the expected frame and units: the walls' "
                             "median distance from the x axis is " + std::to_string(r_outer) +
                             " mm (expected >= " + std::to_string(kMinPlausibleRadius) +
                             " mm); pipewall needs millimetres with the pipe axis on x");
        }
        dtheta_deg = dx / r_outer * 180.0 / M_PI;
    }
    return GridCovering(x_start, x_end, dx, dtheta_deg);
}

json WallJson(const WallReconstructionReport& r) {
    const MarchingCubesReport& mc = r.marching_cubes;
    return {{"points", r.points},
            {"normals", {{"flipped", r.normals.flipped}, {"unsure", r.normals.unsure},
                         {"propagated", r.normals.propagated}, {"unresolved", r.normals.unresolved},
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

json ReconstructionJson(const WallReconstruction& r, double seconds) {
    return {{"stage", "reconstruction"},
            {"seconds", seconds},
            {"classify", {{"inner", r.labels_summary.inner_count}, {"outer", r.labels_summary.outer_count},
                          {"unknown", r.labels_summary.unknown_count}, {"seconds", r.classify_seconds}}},
            {"inner_wall", WallJson(r.inner_report)},
            {"outer_wall", WallJson(r.outer_report)},
            {"upsampling_factor", r.upsampling_factor()}};
}

Walls LoadWalls(const std::vector<std::string>& inputs, json& input_summary) {
    Walls walls;
    if (inputs.size() == 1) {
        walls.both = ReadMesh(inputs[0]);
        input_summary = {{"kind", "mesh"},
                         {"files", inputs},
                         {"vertices", walls.both.vertices.size()},
                         {"triangles", walls.both.triangles.size()}};
    } else if (inputs.size() == 2) {
        walls.inner = ReadMesh(inputs[0]);
        walls.outer = ReadMesh(inputs[1]);
        input_summary = {{"kind", "inner and outer meshes"},
                         {"files", inputs},
                         {"inner_triangles", walls.inner.triangles.size()},
                         {"outer_triangles", walls.outer.triangles.size()}};
    } else {
        throw ConfigError("run: expects one mesh with both walls or two meshes (inner, outer), got " +
                          std::to_string(inputs.size()) + " inputs");
    }
    return walls;
}

}  // namespace

void MapConfig::Validate() const {
    if (!std::isnan(dx) && !(dx > 0)) throw ConfigError("map.dx: must be > 0, got " + std::to_string(dx));
    if (!std::isnan(dtheta_deg) && !(dtheta_deg > 0 && dtheta_deg <= 90)) {
        throw ConfigError("map.dtheta_deg: must be in (0, 90], got " + std::to_string(dtheta_deg));
    }
    if (!std::isnan(x_start) && !std::isnan(x_end) && !(x_end > x_start)) {
        throw ConfigError("map.x_end: must be > map.x_start (" + std::to_string(x_start) + "), got " +
                          std::to_string(x_end));
    }
}

std::vector<FilterStage> PipelineConfig::DefaultFilters() {
    return {MakeFilterStage(VoxelGridParams{}), MakeFilterStage(RadiusOutlierParams{}),
            MakeFilterStage(StatisticalOutlierParams{})};
}

void PipelineConfig::Validate() const {
    for (const auto& stage : filters) stage.Validate();
    reconstruction.Validate();
    if (!(coverage.max_distance >= 0)) {
        throw ConfigError("coverage.max_distance: must be >= 0, got " + std::to_string(coverage.max_distance));
    }
    if (!(coverage.spacing_multiple > 0)) {
        throw ConfigError("coverage.spacing_multiple: must be > 0, got " +
                          std::to_string(coverage.spacing_multiple));
    }
    map.Validate();
    hole_filling.params.Validate();
}

RunReport RunPipeline(const PipelineConfig& config, const RunOptions& options) {
    config.Validate();
    if (options.output_dir.empty()) throw ConfigError("run: an output directory is required");
    const auto run_start = Clock::now();
    const auto progress = [&](const std::string& stage, double fraction) {
        if (options.progress) options.progress(stage, fraction);
    };
    json stages = json::array();

    json input_summary;
    auto t = Clock::now();
    progress("read", 0.0);
    const std::string source = options.inputs.empty() ? "input" : options.inputs.front();
    const bool from_points = options.inputs.size() == 1 &&
                             ProbeGeometryKind(options.inputs[0]) == GeometryKind::kPointCloud;
    Walls walls;
    WallReconstruction reconstruction;
    double default_dx = 0.5;
    if (from_points) {
        const PointCloud scan = ReadPointCloud(source);
        stages.push_back({{"stage", "read"}, {"seconds", SecondsSince(t)}, {"points", scan.size()}});
        input_summary = {{"kind", "point cloud"}, {"files", options.inputs}, {"points", scan.size()},
                         {"has_normals", scan.has_normals()}};

        progress("filters", 0.0);
        const FilterChainResult filtered =
            NamingInput(source, [&] { return RunFilterChain(scan, config.filters); });
        for (const auto& f : filtered.stages) {
            stages.push_back({{"stage", f.type}, {"seconds", f.seconds}, {"points_in", f.points_in},
                              {"points_out", f.points_out}, {"detail", f.detail}});
        }
        progress("filters", 1.0);

        t = Clock::now();
        reconstruction = NamingInput(source, [&] {
            return ReconstructWalls(filtered.cloud, config.reconstruction, options.progress);
        });
        stages.push_back(ReconstructionJson(reconstruction, SecondsSince(t)));
        walls.inner = std::move(reconstruction.inner);
        walls.outer = std::move(reconstruction.outer);
        walls.inner_points = &reconstruction.inner_points;
        walls.outer_points = &reconstruction.outer_points;
        default_dx = DefaultMapStep(config.filters);
    } else {
        walls = LoadWalls(options.inputs, input_summary);
        stages.push_back({{"stage", "read"}, {"seconds", SecondsSince(t)}});
    }

    const MapGrid grid = ResolveGrid(config.map, walls, default_dx, source);

    t = Clock::now();
    progress("measure", 0.0);
    const auto caster = walls.both.empty() ? MakeEmbreeRayCaster(walls.inner, walls.outer)
                                           : MakeEmbreeRayCaster(walls.both);
    MeasureReport measure_report;
    ThicknessMap map = MeasureThickness(*caster, grid, &measure_report);
    progress("measure", 1.0);
    if (measure_report.rays_two_hits < kMinTwoWallFraction * measure_report.rays) {
        throw InputError(source + ": not a pipe seen from the x axis: only " +
                         std::to_string(measure_report.rays_two_hits) + " of " +
                         std::to_string(measure_report.rays) +
                         " radial rays hit both walls; is the pipe axis the x axis?");
    }
    json coverage_summary = {{"enabled", from_points && config.coverage.enabled}};
    if (from_points && config.coverage.enabled) {
        t = Clock::now();
        CoverageParams coverage;
        coverage.max_distance = config.coverage.max_distance;
        coverage.spacing_multiple = config.coverage.spacing_multiple;
        coverage.point_spacing = std::max(reconstruction.inner_report.mean_spacing,
                                          reconstruction.outer_report.mean_spacing);
        const CoverageMaskReport masked =
            MaskUncoveredPixels(map, *walls.inner_points, *walls.outer_points, coverage);
        coverage_summary.update({{"max_distance", masked.max_distance},
                                 {"checked", masked.checked},
                                 {"masked", masked.masked},
                                 {"inner_uncovered", masked.inner_uncovered},
                                 {"outer_uncovered", masked.outer_uncovered}});
        stages.push_back({{"stage", "coverage"}, {"seconds", SecondsSince(t)}, {"masked", masked.masked}});
    }
    stages.push_back({{"stage", "measure"},
                      {"seconds", SecondsSince(t)},
                      {"rays", measure_report.rays},
                      {"rays_two_hits", measure_report.rays_two_hits},
                      {"rays_one_hit", measure_report.rays_one_hit},
                      {"rays_no_hit", measure_report.rays_no_hit},
                      {"rays_extra_hits", measure_report.rays_extra_hits},
                      {"rays_per_second", measure_report.rays_per_second}});

    const MapStats before = ComputeMapStats(map);
    json hole_summary = {{"enabled", config.hole_filling.enabled}};
    if (config.hole_filling.enabled) {
        t = Clock::now();
        const HoleFillReport fill = FillHoles(map, config.hole_filling.params);
        hole_summary.update({{"holes_total", fill.holes_total},
                             {"holes_filled", fill.holes_filled},
                             {"pixels_filled", fill.pixels_filled},
                             {"iterations", fill.iterations}});
        stages.push_back({{"stage", "hole_filling"}, {"seconds", SecondsSince(t)}});
    }
    const MapStats after = ComputeMapStats(map);

    const std::string config_json = PipelineConfigJson(config);
    map.metadata["units"] = "mm";
    map.metadata["mode"] = caster->name();
    map.metadata["frame"] = "input frame taken as the pipe frame (axis = x); transform identity";
    map.metadata["config_hash"] = ConfigHash(config_json);
    map.metadata["version"] = kVersion;

    std::error_code dir_error;
    fs::create_directories(options.output_dir, dir_error);
    if (dir_error) {
        throw IoError(options.output_dir + ": cannot create output directory: " + dir_error.message());
    }
    const fs::path out(options.output_dir);
    RunReport report;
    report.before_filling = before;
    report.after_filling = after;
    report.map_path = (out / "thickness.exr").string();
    report.summary_path = (out / "summary.json").string();

    OutputTransaction outputs;
    outputs.Stage(report.map_path, [&](const std::string& tmp) { WriteThicknessExr(tmp, map); });
    if (config.output.png) {
        report.png_path = (out / "thickness.png").string();
        outputs.Stage(report.png_path, [&](const std::string& tmp) {
            WriteMapPng(tmp, map.grid, map.thickness, map.filled, MapImageOptions{});
        });
    }
    if (config.output.meshes) {
        const auto stage_mesh = [&](const std::string& name, const TriangleMesh& mesh) {
            const std::string path = (out / name).string();
            outputs.Stage(path, [&](const std::string& tmp) { WriteMesh(tmp, mesh); });
            report.mesh_paths.push_back(path);
        };
        if (!walls.both.empty()) {
            stage_mesh("walls.ply", walls.both);
        } else {
            stage_mesh("inner_wall.ply", walls.inner);
            stage_mesh("outer_wall.ply", walls.outer);
        }
    }

    json summary = {
        {"pipewall_version", kVersion},
        {"input", input_summary},
        {"config", json::parse(config_json)},
        {"config_hash", map.metadata["config_hash"]},
        {"grid",
         {{"x_start", grid.x_start},
          {"dx", grid.dx},
          {"n_x", grid.n_x},
          {"n_theta", grid.n_theta},
          {"dtheta_deg", grid.dtheta() * 180.0 / M_PI}}},
        {"stages", stages},
        {"coverage", coverage_summary},
        {"hole_filling", hole_summary},
        {"map_before_filling", StatsJson(before)},
        {"map_after_filling", StatsJson(after)},
        {"outputs",
         {{"thickness_map", report.map_path},
          {"thickness_png", report.png_path},
          {"meshes", report.mesh_paths}}},
        {"seconds_total", SecondsSince(run_start)},
    };
    outputs.StageText(report.summary_path, summary.dump(2) + "\n");
    outputs.Commit();
    return report;
}

}  // namespace pipewall
