#pragma once

// The settings grammar every command shares (run, synth, compare, sweep, batch, filter-sweep,
// stream send, merge, record and replay): a params struct lists its fields once, in a
// `template <typename V> void Visit(V& v, Struct& s)` in namespace pipewall::detail (found through
// the visitor's namespace), and that list serves writing the fully defaulted settings (Writer),
// strict reading (Reader: unknown keys and wrong types are errors), the command line
// (SettingsDoc: each key, its help and its default) and `key=value` (MergeSettings).
// DescribeSettings, SettingsToJson and ReadSettings put these together for a command's struct.

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/settings.h"
#include "pipewall/units.h"

namespace pipewall::detail {

template <typename Enum>
using EnumNames = std::vector<std::pair<std::string, Enum>>;

/// `value` as JSON text for an error message; bytes that are not UTF-8 (a crafted file or
/// `--set`) print as U+FFFD instead of making nlohmann throw while the error is being worded.
inline std::string Shown(const nlohmann::json& value) {
    return value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// Documented fields as Writer and Reader take them: SettingsDoc reads the text, writing and
// reading ignore it.
template <typename Self>
class IgnoresDocs {
   public:
    template <typename T>
    void Field(const std::string& key, T& value, const char* /*doc*/) {
        self().Field(key, value);
    }
    template <typename T>
    void Optional(const std::string& key, T& value, const char* /*doc*/) {
        self().Optional(key, value);
    }
    template <typename E>
    void Enum(const std::string& key, E& value, const EnumNames<E>& names, const char* /*doc*/) {
        self().Enum(key, value, names);
    }

   private:
    Self& self() { return static_cast<Self&>(*this); }
};

// Writes fields into a JSON object.
class Writer : public IgnoresDocs<Writer> {
   public:
    using IgnoresDocs<Writer>::Field;
    using IgnoresDocs<Writer>::Optional;
    using IgnoresDocs<Writer>::Enum;

    explicit Writer(nlohmann::json& object) : object_(object) { object_ = nlohmann::json::object(); }

    template <typename T>
    void Field(const std::string& key, T& value) {
        object_[key] = value;
    }
    void Field(const std::string& key, Eigen::Vector3f& value) {
        object_[key] = {value.x(), value.y(), value.z()};
    }
    void Optional(const std::string& key, double& value) {
        object_[key] = std::isnan(value) ? nlohmann::json(nullptr) : nlohmann::json(value);
    }
    void Optional(const std::string& key, std::array<double, 2>& value) {
        const bool unset = std::isnan(value[0]) || std::isnan(value[1]);
        object_[key] = unset ? nlohmann::json(nullptr) : nlohmann::json(value);
    }
    template <typename T>
    void Optional(const std::string& key, std::optional<T>& value) {
        object_[key] = value ? nlohmann::json(*value) : nlohmann::json(nullptr);
    }
    void Direction(const std::string& key, Eigen::Vector3d& value) {
        object_[key] = value.isZero() ? nlohmann::json(nullptr) : nlohmann::json({value.x(), value.y(), value.z()});
    }
    void Field(const std::string& key, Eigen::Matrix4d& value) {
        nlohmann::json rows = nlohmann::json::array();
        for (int r = 0; r < 4; ++r) rows.push_back({value(r, 0), value(r, 1), value(r, 2), value(r, 3)});
        object_[key] = rows;
    }
    void Field(const std::string& key, Eigen::Vector3d& value) {
        object_[key] = {value.x(), value.y(), value.z()};
    }
    void Field(const std::string& key, LengthUnit& value) { object_[key] = UnitName(value); }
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
    nlohmann::json& object_;
};

// Reads fields from a JSON object; keys nobody asked for are errors, so a typo in a config is
// reported instead of silently ignored (PDAL's rule).
class Reader : public IgnoresDocs<Reader> {
   public:
    using IgnoresDocs<Reader>::Field;
    using IgnoresDocs<Reader>::Optional;
    using IgnoresDocs<Reader>::Enum;

    Reader(const nlohmann::json& object, std::string where) : object_(object), where_(std::move(where)) {
        if (!object_.is_object()) throw ConfigError(where_ + ": must be an object, got " + Shown(object_));
    }

    template <typename T>
    void Field(const std::string& key, T& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        CheckType(key, *j, value);
        try {
            value = j->template get<T>();
        } catch (const nlohmann::json::exception&) {
            throw ConfigError(Name(key) + ": wrong type, got " + Shown(*j));
        }
    }
    void Field(const std::string& key, Eigen::Vector3f& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 3)) throw ConfigError(Name(key) + ": must be [x, y, z], got " + Shown(*j));
        value = {(*j)[0].get<float>(), (*j)[1].get<float>(), (*j)[2].get<float>()};
    }
    void Optional(const std::string& key, double& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!j->is_number()) throw ConfigError(Name(key) + ": must be a number or null, got " + Shown(*j));
        value = j->get<double>();
    }
    void Direction(const std::string& key, Eigen::Vector3d& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 3)) throw ConfigError(Name(key) + ": must be [x, y, z] or null, got " + Shown(*j));
        value = {(*j)[0].get<double>(), (*j)[1].get<double>(), (*j)[2].get<double>()};
        if (value.isZero()) throw ConfigError(Name(key) + ": must not be the zero vector");
    }
    void Field(const std::string& key, Eigen::Matrix4d& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        bool ok = j->is_array() && j->size() == 4;
        for (std::size_t r = 0; ok && r < 4; ++r) ok = IsNumbers((*j)[r], 4);
        if (!ok) throw ConfigError(Name(key) + ": must be 4 rows of 4 numbers, got " + Shown(*j));
        for (int r = 0; r < 4; ++r)
            for (int c = 0; c < 4; ++c) value(r, c) = (*j)[r][c].get<double>();
    }
    void Field(const std::string& key, std::array<double, 2>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 2)) throw ConfigError(Name(key) + ": must be [min, max], got " + Shown(*j));
        value = {(*j)[0].get<double>(), (*j)[1].get<double>()};
    }
    void Optional(const std::string& key, std::array<double, 2>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 2)) {
            throw ConfigError(Name(key) + ": must be [min, max] or null, got " + Shown(*j));
        }
        value = {(*j)[0].get<double>(), (*j)[1].get<double>()};
    }
    // A count or limit that may be unset (null); given, it is checked as its type is.
    template <typename T>
    void Optional(const std::string& key, std::optional<T>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        CheckType(key, *j, T{});
        value = j->template get<T>();
    }
    void Field(const std::string& key, std::vector<double>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!j->is_array() || !IsNumbers(*j, j->size())) {
            throw ConfigError(Name(key) + ": must be a list of numbers, got " + Shown(*j));
        }
        value = j->get<std::vector<double>>();
    }
    void Field(const std::string& key, std::vector<std::string>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        const auto is_string = [](const nlohmann::json& e) { return e.is_string(); };
        if (!j->is_array() || !std::all_of(j->begin(), j->end(), is_string)) {
            throw ConfigError(Name(key) + ": must be a list of strings, got " + Shown(*j));
        }
        value = j->get<std::vector<std::string>>();
    }
    void Field(const std::string& key, Eigen::Vector3d& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (!IsNumbers(*j, 3)) throw ConfigError(Name(key) + ": must be [x, y, z], got " + Shown(*j));
        value = {(*j)[0].get<double>(), (*j)[1].get<double>(), (*j)[2].get<double>()};
    }
    void Field(const std::string& key, LengthUnit& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        const std::optional<LengthUnit> unit =
            j->is_string() ? ParseUnit(j->get<std::string>()) : std::nullopt;
        if (!unit) throw ConfigError(Name(key) + ": must be one of mm, cm, m, in, got " + Shown(*j));
        value = *unit;
    }
    void Units(const std::string& key, std::optional<LengthUnit>& value) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        if (j->is_string() && j->get<std::string>() == "auto") {
            value.reset();
            return;
        }
        value = j->is_string() ? ParseUnit(j->get<std::string>()) : std::nullopt;
        if (!value) throw ConfigError(Name(key) + ": must be one of auto, mm, cm, m, in, got " + Shown(*j));
    }
    template <typename E>
    void Enum(const std::string& key, E& value, const EnumNames<E>& names) {
        const nlohmann::json* j = Find(key);
        if (!j) return;
        std::string allowed;
        for (const auto& [name, v] : names) {
            if (j->is_string() && j->get<std::string>() == name) {
                value = v;
                return;
            }
            allowed += (allowed.empty() ? "" : ", ") + name;
        }
        throw ConfigError(Name(key) + ": must be one of " + allowed + ", got " + Shown(*j));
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
    const nlohmann::json* Take(const std::string& key) { return Find(key); }

   private:
    static bool IsNumbers(const nlohmann::json& j, std::size_t count) {
        if (!j.is_array() || j.size() != count) return false;
        return std::all_of(j.begin(), j.end(), [](const nlohmann::json& e) { return e.is_number(); });
    }
    const nlohmann::json* Find(const std::string& key) {
        used_.insert(key);
        const auto it = object_.find(key);
        return it == object_.end() || it->is_null() ? nullptr : &*it;
    }
    // nlohmann converts 2.5 and 1e12 to an int and true to a double silently; a count given as
    // 2.5, a value the field cannot hold or a bool for a number is a mistake.
    template <typename T>
    void CheckType(const std::string& key, const nlohmann::json& j, const T&) const {
        if constexpr (std::is_same_v<T, bool>) {
            if (!j.is_boolean()) throw ConfigError(Name(key) + ": must be true or false, got " + Shown(j));
        } else if constexpr (std::is_integral_v<T>) {
            const bool fits =
                j.is_number_unsigned()
                    ? j.get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())
                    : j.is_number_integer() && j.get<std::int64_t>() >= std::int64_t(std::numeric_limits<T>::min()) &&
                          (j.get<std::int64_t>() < 0 ||
                           std::uint64_t(j.get<std::int64_t>()) <= std::uint64_t(std::numeric_limits<T>::max()));
            if (!j.is_number_integer()) {
                throw ConfigError(Name(key) + ": must be an integer, got " + Shown(j));
            }
            if (!fits) {
                throw ConfigError(Name(key) + ": must be an integer in [" +
                                  std::to_string(std::numeric_limits<T>::min()) + ", " +
                                  std::to_string(std::numeric_limits<T>::max()) + "], got " + Shown(j));
            }
        } else if constexpr (std::is_floating_point_v<T>) {
            if (!j.is_number()) throw ConfigError(Name(key) + ": must be a number, got " + Shown(j));
            if (!std::isfinite(j.get<T>())) {
                throw ConfigError(Name(key) + ": out of range, got " + Shown(j));
            }
        }
    }

    const nlohmann::json& object_;
    std::string where_;
    std::set<std::string> used_;
};

// Collects each documented field's key, help and default for the command line.
class SettingsDoc {
   public:
    template <typename T>
    void Field(const std::string& key, T& value, const char* doc) {
        nlohmann::json holder;
        Writer(holder).Field(key, value);
        Add(key, doc, holder[key], FormOf<T>());
    }
    template <typename T>
    void Optional(const std::string& key, T& value, const char* doc) {
        nlohmann::json holder;
        Writer(holder).Optional(key, value);
        Add(key, doc, holder[key], FormOf<T>());
    }
    template <typename E>
    void Enum(const std::string& key, E& value, const EnumNames<E>& names, const char* doc) {
        nlohmann::json holder;
        Writer(holder).Enum(key, value, names);
        Add(key, doc, holder[key], {SettingInfo::Kind::kValue, 1});
    }
    std::vector<SettingInfo> Take() { return std::move(settings_); }

   private:
    using Form = std::pair<SettingInfo::Kind, int>;  // kind and arity

    template <typename T>
    static Form FormOf() {
        using Kind = SettingInfo::Kind;
        if constexpr (std::is_same_v<T, bool>) {
            return {Kind::kSwitch, 1};
        } else if constexpr (std::is_same_v<T, Eigen::Vector3d>) {
            return {Kind::kList, 3};
        } else if constexpr (std::is_same_v<T, std::array<double, 2>>) {
            return {Kind::kList, 2};
        } else if constexpr (std::is_same_v<T, std::vector<double>>) {
            return {Kind::kList, 0};
        } else if constexpr (std::is_same_v<T, std::vector<std::string>>) {
            return {Kind::kTextList, 0};
        } else {
            return {Kind::kValue, 1};
        }
    }
    void Add(const std::string& key, const char* doc, const nlohmann::json& value, Form form) {
        settings_.push_back(SettingInfo{key, doc, value.dump(), form.first, form.second});
    }

    std::vector<SettingInfo> settings_;
};

template <typename Struct>
void Writer::Object(const std::string& key, Struct& value) {
    Writer child(object_[key]);
    Visit(child, value);
}

template <typename Struct>
void Reader::Object(const std::string& key, Struct& value) {
    const nlohmann::json* j = Find(key);
    if (!j) return;
    Reader child(*j, Name(key));
    Visit(child, value);
    child.RejectUnknown();
}

/// `key=value` of a `--set` or a command-line flag: the dotted key's parts and the value, parsed
/// as JSON when it is JSON (3, true, [1, 2]) and kept as a string otherwise (mm, a path).
struct SettingAssignment {
    std::string key;
    std::vector<std::string> parts;
    std::string raw;
    nlohmann::json value;
};

/// Throws ConfigError (`<source>: --set expects key=value ...`) for text that is not key=value.
SettingAssignment ParseSettingAssignment(const std::string& text, const std::string& source);

/// Sets the value at `assignment.parts[first..]` below `node`, creating objects on the way; a part
/// that names a value, not an object, throws ConfigError naming it.
void AssignBelow(nlohmann::json& node, const SettingAssignment& assignment, std::size_t first,
                 const std::string& source);

/// The settings file at `path` (JSON, comments allowed) as an object: IoError when it cannot be
/// opened, ConfigError when it is not JSON or not an object.
nlohmann::json ReadSettingsFile(const std::string& path);

/// `defaults`, patched by the file at `path` (none when empty; lists replace lists whole, nulls
/// drop) and then by each `key=value` of `assignments` in order.
nlohmann::json MergeSettings(nlohmann::json defaults, const std::string& path,
                           const std::vector<std::string>& assignments, const std::string& source);

/// Every documented field of `Struct` as a setting, with the defaults of `defaults`.
template <typename Struct>
std::vector<SettingInfo> DescribeSettings(Struct defaults) {
    SettingsDoc doc;
    Visit(doc, defaults);
    return doc.Take();
}

/// `value`'s settings as a JSON object: every key its Visit lists.
template <typename Struct>
nlohmann::json SettingsToJson(Struct value) {
    nlohmann::json object;
    Writer writer(object);
    Visit(writer, value);
    return object;
}

/// `Struct`'s defaults patched by the settings file at `path` (none when empty) and then by each
/// `key=value` of `assignments` in order, read strictly: an unknown key or a wrong type throws
/// ConfigError naming `<where>.<key>`, after the file when there is one.
template <typename Struct>
Struct ReadSettings(const std::string& where, const std::string& path,
                    const std::vector<std::string>& assignments) {
    const nlohmann::json settings =
        MergeSettings(SettingsToJson(Struct{}), path, assignments, path.empty() ? where : path);
    Struct value;
    Reader reader(settings, path.empty() ? where : path + ": " + where);
    Visit(reader, value);
    reader.RejectUnknown();
    return value;
}

/// Runs `validate` (a Validate of what ReadSettings read); its ConfigError gets the settings file
/// `path` in front when there is one, as the Reader's errors do.
template <typename Validate>
void ValidateSettings(const std::string& path, Validate validate) {
    try {
        validate();
    } catch (const ConfigError& e) {
        if (path.empty()) throw;
        throw ConfigError(path + ": " + e.what());
    }
}

}  // namespace pipewall::detail
