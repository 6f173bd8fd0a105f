// The only place that maps between JSON and the pipeline's C++ config structs. Each struct's
// fields are listed once, in a Visit function, and that list serves both directions (the
// grammar every command shares, json/settings.h): reading (strict: unknown keys and wrong types
// are errors) and writing the fully defaulted config.
#include "pipeline/detail/json_config.h"

#include <string>
#include <vector>

#include "json/settings.h"
#include "pipewall/error.h"

namespace pipewall {
namespace detail {
namespace {

using nlohmann::json;

const EnumNames<PassThroughField> kPassThroughFields = {{"x", PassThroughField::kX},
                                                        {"y", PassThroughField::kY},
                                                        {"z", PassThroughField::kZ},
                                                        {"radius", PassThroughField::kRadius}};

const EnumNames<MeasureMode> kMeasureModes = {{"embree", MeasureMode::kEmbree},
                                               {"octree", MeasureMode::kOctree},
                                               {"both", MeasureMode::kBoth}};
const EnumNames<FrameMode> kFrameModes = {{"auto", FrameMode::kAuto},
                                           {"identity", FrameMode::kIdentity},
                                           {"matrix", FrameMode::kMatrix}};
const EnumNames<AxialOrigin> kAxialOrigins = {{"start", AxialOrigin::kScanStart},
                                              {"input", AxialOrigin::kInput}};
const EnumNames<OctreeCloud> kOctreeClouds = {{"upsampled", OctreeCloud::kUpsampled},
                                              {"filtered", OctreeCloud::kFiltered}};
const EnumNames<OctreeHit> kOctreeHits = {{"voxel_centre", OctreeHit::kVoxelCentre},
                                          {"surface", OctreeHit::kSurface}};

}  // namespace

// Outside the unnamed namespace: the settings visitors find Visit through their own namespace.
template <typename V>
void Visit(V& v, PointResolutionParams& p) {
    v.Field("sample_fraction", p.sample_fraction);
    v.Field("seed", p.seed);
    v.Field("axis_only_x", p.axis_only_x);
}
template <typename V>
void Visit(V& v, CropBoxParams& p) {
    v.Field("min", p.min);
    v.Field("max", p.max);
    v.Field("negative", p.negative);
}
template <typename V>
void Visit(V& v, PassThroughParams& p) {
    v.Enum("field", p.field, kPassThroughFields);
    v.Field("min", p.min);
    v.Field("max", p.max);
    v.Field("negative", p.negative);
}
template <typename V>
void Visit(V& v, VoxelGridParams& p) {
    v.Field("leaf_size", p.leaf_size);
}
template <typename V>
void Visit(V& v, RadiusOutlierParams& p) {
    v.Field("radius", p.radius);
    v.Field("radius_factor", p.radius_factor);
    v.Field("min_neighbors", p.min_neighbors);
    v.Object("resolution", p.resolution);
}
template <typename V>
void Visit(V& v, StatisticalOutlierParams& p) {
    v.Field("mean_k", p.mean_k);
    v.Field("radius_factor", p.radius_factor);
    v.Field("multiplier", p.multiplier);
    v.Object("resolution", p.resolution);
}
template <typename V>
void Visit(V& v, WallClassifyParams& p) {
    v.Field("bin_length", p.bin_length);
    v.Field("bin_angle_deg", p.bin_angle_deg);
    v.Field("min_gap", p.min_gap);
    v.Field("min_points", p.min_points);
    v.Field("neighborhood_bins", p.neighborhood_bins);
    v.Field("outlier_distance", p.outlier_distance);
    v.Field("cluster_gap", p.cluster_gap);
}
template <typename V>
void Visit(V& v, SheetFilterParams& p) {
    v.Field("enabled", p.enabled);
    v.Field("max_distance", p.max_distance);
    v.Field("cell_spacing", p.cell_spacing);
}
template <typename V>
void Visit(V& v, NormalParams& p) {
    v.Field("k", p.k);
    v.Field("unsure_threshold", p.unsure_threshold);
    v.Field("max_plane_distance", p.max_plane_distance);
}
template <typename V>
void Visit(V& v, RimlsParams& p) {
    v.Field("filter_scale", p.filter_scale);
    v.Field("sigma_r", p.sigma_r);
    v.Field("sigma_n", p.sigma_n);
    v.Field("max_fitting_iterations", p.max_fitting_iterations);
    v.Field("max_projection_iterations", p.max_projection_iterations);
    v.Field("projection_threshold", p.projection_threshold);
    v.Field("density_k", p.density_k);
    v.Field("h_clamp_low_percentile", p.h_clamp_low_percentile);
    v.Field("h_clamp_high_percentile", p.h_clamp_high_percentile);
    v.Field("min_neighbors", p.min_neighbors);
}
template <typename V>
void Visit(V& v, MarchingCubesParams& p) {
    v.Field("block_size", p.block_size);
    v.Field("min_valid_corners", p.min_valid_corners);
    v.Field("project_vertices", p.project_vertices);
    v.Field("max_projection_shift_cells", p.max_projection_shift_cells);
    v.Field("band_fraction", p.band_fraction);
}
template <typename V>
void Visit(V& v, MeshCleanupParams& p) {
    v.Field("min_component_fraction", p.min_component_fraction);
    v.Field("min_component_area", p.min_component_area);
}
template <typename V>
void Visit(V& v, ReconstructionParams& p) {
    v.Optional("cell_size", p.cell_size);
    v.Field("cell_size_spacing", p.cell_size_spacing);
    v.Field("grid_resolution", p.grid_resolution);
    v.Object("classify", p.classify);
    v.Object("sheet", p.sheet);
    v.Object("normals", p.normals);
    v.Object("rimls", p.rimls);
    v.Object("marching_cubes", p.marching_cubes);
    v.Object("cleanup", p.cleanup);
}
template <typename V>
void Visit(V& v, UpsamplingParams& p) {
    v.Optional("spacing", p.spacing);
    v.Field("grid_resolution", p.grid_resolution);
    v.Field("factor", p.factor);
    v.Field("max_sample_distance", p.max_sample_distance);
    v.Field("max_points", p.max_points);
}
template <typename V>
void Visit(V& v, CoverageConfig& p) {
    v.Field("enabled", p.enabled);
    v.Field("max_distance", p.params.max_distance);
    v.Field("spacing_multiple", p.params.spacing_multiple);
    v.Field("local_neighbors", p.params.local_neighbors);
    v.Field("max_spacing_ratio", p.params.max_spacing_ratio);
    v.Field("rim_share", p.params.rim_share);
    v.Optional("min_masked_area", p.params.min_masked_area);
}
template <typename V>
void Visit(V& v, MeasurementConfig& p) {
    v.Enum("mode", p.mode, kMeasureModes);
    v.Field("voxel_resolution", p.voxel_resolution);
    v.Enum("octree_cloud", p.octree_cloud, kOctreeClouds);
    v.Enum("octree_hit", p.octree_hit, kOctreeHits);
    v.Field("normal_thickness", p.normal_thickness);
    v.Field("sigma", p.sigma);
}
template <typename V>
void Visit(V& v, MetalLossParams& p) {
    v.Field("enabled", p.enabled);
    v.Optional("nominal", p.nominal);
    v.Field("threshold", p.threshold);
    v.Field("min_area", p.min_area);
    v.Field("block_length", p.block_length);
    v.Field("block_degrees", p.block_degrees);
}
template <typename V>
void Visit(V& v, MapConfig& p) {
    v.Optional("x_min", p.x_min);
    v.Optional("x_max", p.x_max);
    v.Optional("dx", p.dx);
    v.Optional("dtheta_deg", p.dtheta_deg);
    v.Field("min_coverage", p.min_coverage);
}
template <typename V>
void Visit(V& v, UnitsParams& p) {
    v.Units("units", p.units);
    v.Field("expected_radius", p.expected_radius);
    v.Field("expected_wall", p.expected_wall);
}
template <typename V>
void Visit(V& v, FrameParams& p) {
    v.Enum("mode", p.mode, kFrameModes);
    v.Field("matrix", p.matrix);
    v.Direction("theta_zero", p.theta_zero);
    v.Direction("x_direction", p.x_direction);
    v.Enum("x_origin", p.x_origin, kAxialOrigins);
    v.Field("max_residual", p.max_residual);
    v.Field("min_angular_coverage", p.min_angular_coverage);
    v.Field("max_bend", p.max_bend);
    v.Field("sample_points", p.sample_points);
    v.Field("end_margin", p.end_margin);
}
template <typename V>
void Visit(V& v, HoleFillConfig& p) {
    v.Field("enabled", p.enabled);
    v.Field("max_diameter", p.params.max_diameter);
    v.Field("reference_radius", p.params.reference_radius);
    v.Field("max_iterations", p.params.max_iterations);
}
template <typename V>
void Visit(V& v, OutputConfig& p) {
    v.Field("png", p.png);
    v.Field("meshes", p.meshes);
    v.Field("mesh_tolerance", p.mesh_tolerance);
    v.Field("wall_points", p.wall_points);
    v.Field("upsampled_points", p.upsampled_points);
    v.Field("report", p.report);
}

template <typename V>
void Visit(V& v, LimitsConfig& p) {
    v.Optional("memory_gib", p.memory_gib);
}

namespace {

json FiltersToJson(const std::vector<FilterStage>& stages) {
    json list = json::array();
    for (FilterStage stage : stages) {
        json j;
        std::visit([&](auto& params) {
            Writer w(j);
            Visit(w, params);
        }, stage.params);
        j["type"] = stage.type;
        list.push_back(std::move(j));
    }
    return list;
}

std::vector<FilterStage> FiltersFromJson(const json& list, const std::string& source) {
    if (!list.is_array()) throw ConfigError(source + ": filters: must be a list of stages");
    std::vector<FilterStage> stages;
    for (std::size_t i = 0; i < list.size(); ++i) {
        const json& j = list[i];
        const std::string where = source + ": filters[" + std::to_string(i) + "]";
        if (!j.is_object() || !j.contains("type") || !j["type"].is_string()) {
            throw ConfigError(where + ": needs a \"type\" such as \"filters.voxelgrid\"");
        }
        FilterStage stage;
        try {
            stage = MakeDefaultFilterStage(j["type"].get<std::string>());
        } catch (const ConfigError& e) {
            throw ConfigError(where + ": " + e.what());
        }
        Reader r(j, where + " (" + stage.type + ")");
        std::string type;
        r.Field("type", type);
        std::visit([&](auto& params) { Visit(r, params); }, stage.params);
        r.RejectUnknown();
        stages.push_back(std::move(stage));
    }
    return stages;
}

// Keys that were renamed (`section.key`), refused with what they became: read as unknown keys
// they would not say why. map.x_start, the slices' lower bound, read like the x_start of the EXR
// header and summary.json, which is the first row's centre.
struct RenamedKey {
    const char* old_key;
    const char* new_key;
    const char* meaning;
};
const RenamedKey kRenamedKeys[] = {
    {"map.x_start", "map.x_min",
     "the lower x bound of the slices, mm; pipewall:x_start in the EXR header and grid.x_start in "
     "summary.json are the first row's centre"},
    {"map.x_end", "map.x_max", "the upper x bound of the slices, mm"},
};

void RejectRenamedKeys(const json& root, const std::string& source) {
    for (const RenamedKey& renamed : kRenamedKeys) {
        const std::string old_key = renamed.old_key;
        const std::size_t dot = old_key.find('.');
        const auto section = root.find(old_key.substr(0, dot));
        if (section != root.end() && section->is_object() &&
            section->contains(old_key.substr(dot + 1))) {
            throw ConfigError(source + ": " + old_key + " was renamed " + renamed.new_key + " (" +
                              renamed.meaning + ")");
        }
    }
}

// Applies `a.b.c=value` to a JSON tree. A key under `filters.<type>.` applies to every stage of
// that type in the filter list (PDAL substitutions), so one flag retunes the whole chain.
void ApplyOverride(json& root, const std::string& override_text, const std::string& source) {
    const SettingAssignment assignment = ParseSettingAssignment(override_text, source);
    const std::vector<std::string>& parts = assignment.parts;
    if (parts[0] == "filters" && parts.size() >= 2) {
        const std::string type = "filters." + parts[1];
        if (parts.size() == 2) {
            throw ConfigError(source + ": --set " + assignment.key + ": name a key of the stage, as in " +
                              assignment.key + ".<key>=value, got " + assignment.raw);
        }
        std::size_t matched = 0;
        if (root["filters"].is_array()) {
            for (auto& stage : root["filters"]) {
                if (!stage.is_object() || stage.value("type", "") != type) continue;
                AssignBelow(stage, assignment, 2, source);
                ++matched;
            }
        }
        if (!matched) throw ConfigError(source + ": --set " + assignment.key + ": no stage of type " + type);
        return;
    }
    AssignBelow(root, assignment, 0, source);
}

}  // namespace

json ToJson(const PipelineConfig& config) {
    PipelineConfig copy = config;
    json root = json::object();
    Writer w(root);
    w.Object("input", copy.input);
    w.Object("frame", copy.frame);
    root["filters"] = FiltersToJson(copy.filters);
    w.Object("reconstruction", copy.reconstruction);
    w.Object("upsampling", copy.upsampling);
    w.Object("coverage", copy.coverage);
    w.Object("measurement", copy.measurement);
    w.Object("map", copy.map);
    w.Object("hole_filling", copy.hole_filling);
    w.Object("metal_loss", copy.metal_loss);
    w.Object("output", copy.output);
    w.Object("limits", copy.limits);
    return root;
}

PipelineConfig FromJson(const json& root, const std::string& source) {
    RejectRenamedKeys(root, source);
    PipelineConfig config;
    Reader r(root, source);
    config.filters.clear();
    // The filter list is read apart: each stage's params type follows from its "type" member.
    r.Object("input", config.input);
    r.Object("frame", config.frame);
    if (const json* filters = r.Take("filters")) config.filters = FiltersFromJson(*filters, source);
    r.Object("reconstruction", config.reconstruction);
    r.Object("upsampling", config.upsampling);
    r.Object("coverage", config.coverage);
    r.Object("measurement", config.measurement);
    r.Object("map", config.map);
    r.Object("hole_filling", config.hole_filling);
    r.Object("metal_loss", config.metal_loss);
    r.Object("output", config.output);
    r.Object("limits", config.limits);
    r.RejectUnknown();
    try {
        config.Validate();
    } catch (const ConfigError& e) {
        throw ConfigError(source + ": " + e.what());
    }
    return config;
}

}  // namespace detail

PipelineConfig LoadPipelineConfig(const std::string& path,
                                  const std::vector<std::string>& overrides) {
    using nlohmann::json;
    const std::string source = path.empty() ? "config" : path;
    json root = detail::ToJson(PipelineConfig{});
    // merge_patch replaces lists whole (a file's filter list replaces the default chain) and
    // drops explicit nulls, which then read as "derive from the data" anyway.
    if (!path.empty()) root.merge_patch(detail::ReadSettingsFile(path));
    for (const auto& o : overrides) detail::ApplyOverride(root, o, source);
    return detail::FromJson(root, source);
}

std::string PipelineConfigJson(const PipelineConfig& config) {
    return detail::ToJson(config).dump(2);
}

}  // namespace pipewall
