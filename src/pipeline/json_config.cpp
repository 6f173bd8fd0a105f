// The only place that maps between JSON and the pipeline's C++ config structs. Each struct's
// fields are listed once, in a Visit function, and that list serves both directions: reading
// (strict: unknown keys and wrong types are errors) and writing the fully defaulted config.
#include "pipeline/detail/json_config.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "pipewall/error.h"

namespace pipewall {
namespace detail {
namespace {

using nlohmann::json;

template <typename Enum>
using EnumNames = std::vector<std::pair<std::string, Enum>>;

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

// Writes fields into a JSON object.
class Writer {
   public:
    explicit Writer(json& object) : object_(object) { object_ = json::object(); }

    template <typename T>
    void Field(const std::string& key, T& value) {
        object_[key] = value;
    }
    void Field(const std::string& key, Eigen::Vector3f& value) {
        object_[key] = {value.x(), value.y(), value.z()};
    }
    void Optional(const std::string& key, double& value) {
        object_[key] = std::isnan(value) ? json(nullptr) : json(value);
    }
    void Direction(const std::string& key, Eigen::Vector3d& value) {
        object_[key] = value.isZero() ? json(nullptr) : json({value.x(), value.y(), value.z()});
    }
    void Field(const std::string& key, Eigen::Matrix4d& value) {
        json rows = json::array();
        for (int r = 0; r < 4; ++r) rows.push_back({value(r, 0), value(r, 1), value(r, 2), value(r, 3)});
        object_[key] = rows;
    }
    void Units(const std::string& key, std::optional<LengthUnit>& value) {
        object_[key] = value ? UnitName(*value) : "auto";
    }
    template <typename E>
    void Enum(const std::string& key, E& value, const EnumNames<E>& names) {
        for (const auto& [name, v] : names) {
            if (v == value) object_[key] = name;
        }
    }
    template <typename Struct>
    void Object(const std::string& key, Struct& value);

   private:
    json& object_;
};

// Reads fields from a JSON object; keys nobody asked for are errors, so a typo in a config is
// reported instead of silently ignored (PDAL's rule).
class Reader {
   public:
    Reader(const json& object, std::string where) : object_(object), where_(std::move(where)) {
        if (!object_.is_object()) throw ConfigError(where_ + ": must be an object, got " + object_.dump());
    }

    template <typename T>
    void Field(const std::string& key, T& value) {
        const json* j = Find(key);
        if (!j) return;
        CheckType(key, *j, value);
        try {
            value = j->template get<T>();
        } catch (const json::exception&) {
            throw ConfigError(Name(key) + ": wrong type, got " + j->dump());
        }
    }
    void Field(const std::string& key, Eigen::Vector3f& value) {
        const json* j = Find(key);
        if (!j) return;
        if (!j->is_array() || j->size() != 3 || !(*j)[0].is_number() || !(*j)[1].is_number() ||
            !(*j)[2].is_number()) {
            throw ConfigError(Name(key) + ": must be [x, y, z], got " + j->dump());
        }
        value = {(*j)[0].get<float>(), (*j)[1].get<float>(), (*j)[2].get<float>()};
    }
    void Optional(const std::string& key, double& value) {
        const json* j = Find(key);
        if (!j) return;
        if (!j->is_number()) throw ConfigError(Name(key) + ": must be a number or null, got " + j->dump());
        value = j->get<double>();
    }
    void Direction(const std::string& key, Eigen::Vector3d& value) {
        const json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 3)) throw ConfigError(Name(key) + ": must be [x, y, z] or null, got " + j->dump());
        value = {(*j)[0].get<double>(), (*j)[1].get<double>(), (*j)[2].get<double>()};
        if (value.isZero()) throw ConfigError(Name(key) + ": must not be the zero vector");
    }
    void Field(const std::string& key, Eigen::Matrix4d& value) {
        const json* j = Find(key);
        if (!j) return;
        bool ok = j->is_array() && j->size() == 4;
        for (std::size_t r = 0; ok && r < 4; ++r) ok = IsNumbers((*j)[r], 4);
        if (!ok) throw ConfigError(Name(key) + ": must be 4 rows of 4 numbers, got " + j->dump());
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) value(r, c) = (*j)[r][c].get<double>();
    }
    void Field(const std::string& key, std::array<double, 2>& value) {
        const json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 2)) throw ConfigError(Name(key) + ": must be [min, max], got " + j->dump());
        value = {(*j)[0].get<double>(), (*j)[1].get<double>()};
    }
    void Units(const std::string& key, std::optional<LengthUnit>& value) {
        const json* j = Find(key);
        if (!j) return;
        if (j->is_string() && j->get<std::string>() == "auto") {
            value.reset();
            return;
        }
        value = j->is_string() ? ParseUnit(j->get<std::string>()) : std::nullopt;
        if (!value) throw ConfigError(Name(key) + ": must be one of auto, mm, cm, m, in, got " + j->dump());
    }
    template <typename E>
    void Enum(const std::string& key, E& value, const EnumNames<E>& names) {
        const json* j = Find(key);
        if (!j) return;
        std::string allowed;
        for (const auto& [name, v] : names) {
            if (j->is_string() && j->get<std::string>() == name) {
                value = v;
                return;
            }
            allowed += (allowed.empty() ? "" : ", ") + name;
        }
        throw ConfigError(Name(key) + ": must be one of " + allowed + ", got " + j->dump());
    }
    template <typename Struct>
    void Object(const std::string& key, Struct& value);

    void RejectUnknown() const {
        for (const auto& [key, value] : object_.items()) {
            if (!used_.count(key)) throw ConfigError(where_ + ": unknown key \"" + key + "\"");
        }
    }
    std::string Name(const std::string& key) const { return where_ + "." + key; }

    /// The member `key` (marked as known), or null when absent or JSON null.
    const json* Take(const std::string& key) { return Find(key); }

   private:
    static bool IsNumbers(const json& j, std::size_t count) {
        if (!j.is_array() || j.size() != count) return false;
        return std::all_of(j.begin(), j.end(), [](const json& e) { return e.is_number(); });
    }
    const json* Find(const std::string& key) {
        used_.insert(key);
        const auto it = object_.find(key);
        return it == object_.end() || it->is_null() ? nullptr : &*it;
    }
    // nlohmann converts 2.5 and 1e12 to an int and true to a double silently; a count given as
    // 2.5, a value the field cannot hold or a bool for a number is a mistake.
    template <typename T>
    void CheckType(const std::string& key, const json& j, const T&) const {
        if constexpr (std::is_same_v<T, bool>) {
            if (!j.is_boolean()) throw ConfigError(Name(key) + ": must be true or false, got " + j.dump());
        } else if constexpr (std::is_integral_v<T>) {
            const bool fits =
                j.is_number_unsigned()
                    ? j.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())
                    : j.is_number_integer() && j.get<std::int64_t>() >= std::int64_t(std::numeric_limits<T>::min()) &&
                          (j.get<std::int64_t>() < 0 ||
                           std::uint64_t(j.get<std::int64_t>()) <= std::uint64_t(std::numeric_limits<T>::max()));
            if (!j.is_number_integer()) {
                throw ConfigError(Name(key) + ": must be an integer, got " + j.dump());
            }
            if (!fits) {
                throw ConfigError(Name(key) + ": must be an integer in [" +
                                  std::to_string(std::numeric_limits<T>::min()) + ", " +
                                  std::to_string(std::numeric_limits<T>::max()) + "], got " + j.dump());
            }
        } else if constexpr (std::is_floating_point_v<T>) {
            if (!j.is_number()) throw ConfigError(Name(key) + ": must be a number, got " + j.dump());
            if (!std::isfinite(j.get<T>())) {
                throw ConfigError(Name(key) + ": out of range, got " + j.dump());
            }
        }
    }

    const json& object_;
    std::string where_;
    std::set<std::string> used_;
};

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
    v.Field("wall_points", p.wall_points);
    v.Field("upsampled_points", p.upsampled_points);
    v.Field("report", p.report);
}

template <typename V>
void Visit(V& v, LimitsConfig& p) {
    v.Optional("memory_gib", p.memory_gib);
}

template <typename Struct>
void Writer::Object(const std::string& key, Struct& value) {
    Writer child(object_[key]);
    Visit(child, value);
}

template <typename Struct>
void Reader::Object(const std::string& key, Struct& value) {
    const json* j = Find(key);
    if (!j) return;
    Reader child(*j, Name(key));
    Visit(child, value);
    child.RejectUnknown();
}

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
    const auto eq = override_text.find('=');
    if (eq == std::string::npos || eq == 0) {
        throw ConfigError(source + ": --set expects key=value, got \"" + override_text + "\"");
    }
    const std::string key = override_text.substr(0, eq);
    const std::string raw = override_text.substr(eq + 1);
    json value = json::parse(raw, nullptr, /*allow_exceptions=*/false);
    if (value.is_discarded()) value = raw;

    std::vector<std::string> parts;
    std::stringstream stream(key);
    for (std::string part; std::getline(stream, part, '.');) {
        if (part.empty()) throw ConfigError(source + ": --set " + key + ": empty key part");
        parts.push_back(part);
    }
    // Walks `parts[first..]` from `node`, creating objects on the way; a part that names a
    // value, not an object, is the user's mistake, not nlohmann's type_error.
    const auto set_below = [&](json* node, std::size_t first) {
        for (std::size_t i = first; i < parts.size(); ++i) {
            if (!node->is_object()) {
                throw ConfigError(source + ": --set " + key + ": " +
                                  (i > 0 ? parts[i - 1] : std::string("the config")) +
                                  " is not an object, got " + node->dump());
            }
            node = &(*node)[parts[i]];
        }
        *node = value;
    };
    if (parts[0] == "filters" && parts.size() >= 2) {
        const std::string type = "filters." + parts[1];
        if (parts.size() == 2) {
            throw ConfigError(source + ": --set " + key + ": name a key of the stage, as in " +
                              key + ".<key>=value, got " + raw);
        }
        std::size_t matched = 0;
        if (root["filters"].is_array()) {
            for (auto& stage : root["filters"]) {
                if (!stage.is_object() || stage.value("type", "") != type) continue;
                set_below(&stage, 2);
                ++matched;
            }
        }
        if (!matched) throw ConfigError(source + ": --set " + key + ": no stage of type " + type);
        return;
    }
    set_below(&root, 0);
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
    if (!path.empty()) {
        std::ifstream in(path);
        if (!in) throw IoError(path + ": cannot open config file");
        json file = json::parse(in, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/true);
        if (file.is_discarded()) throw ConfigError(path + ": not valid JSON");
        if (!file.is_object()) throw ConfigError(path + ": top level must be an object");
        // merge_patch replaces lists whole (a file's filter list replaces the default chain) and
        // drops explicit nulls, which then read as "derive from the data" anyway.
        root.merge_patch(file);
    }
    for (const auto& o : overrides) detail::ApplyOverride(root, o, source);
    return detail::FromJson(root, source);
}

std::string PipelineConfigJson(const PipelineConfig& config) {
    return detail::ToJson(config).dump(2);
}

}  // namespace pipewall
