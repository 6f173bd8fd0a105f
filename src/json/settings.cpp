#include "json/settings.h"

#include <fstream>
#include <sstream>

namespace pipewall::detail {

using nlohmann::json;

SettingAssignment ParseSettingAssignment(const std::string& text, const std::string& source) {
    const auto eq = text.find('=');
    if (eq == std::string::npos || eq == 0) {
        throw ConfigError(source + ": --set expects key=value, got \"" + text + "\"");
    }
    SettingAssignment assignment;
    assignment.key = text.substr(0, eq);
    assignment.raw = text.substr(eq + 1);
    assignment.value = json::parse(assignment.raw, nullptr, /*allow_exceptions=*/false);
    if (assignment.value.is_discarded()) assignment.value = assignment.raw;
    std::stringstream stream(assignment.key);
    for (std::string part; std::getline(stream, part, '.');) {
        if (part.empty()) throw ConfigError(source + ": --set " + assignment.key + ": empty key part");
        assignment.parts.push_back(part);
    }
    return assignment;
}

void AssignBelow(json& node, const SettingAssignment& assignment, std::size_t first,
                 const std::string& source) {
    json* at = &node;
    const std::vector<std::string>& parts = assignment.parts;
    for (std::size_t i = first; i < parts.size(); ++i) {
        // A part that names a value, not an object, is the user's mistake, not nlohmann's
        // type_error.
        if (!at->is_object()) {
            throw ConfigError(source + ": --set " + assignment.key + ": " +
                              (i > 0 ? parts[i - 1] : std::string("the config")) +
                              " is not an object, got " + Shown(*at));
        }
        at = &(*at)[parts[i]];
    }
    *at = assignment.value;
}

json ReadSettingsFile(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw IoError(path + ": cannot open config file");
    json file = json::parse(in, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/true);
    if (file.is_discarded()) throw ConfigError(path + ": not valid JSON");
    if (!file.is_object()) throw ConfigError(path + ": top level must be an object");
    return file;
}

json MergeSettings(json defaults, const std::string& path, const std::vector<std::string>& assignments,
                   const std::string& source) {
    // merge_patch replaces lists whole and drops explicit nulls, which then read as the default.
    if (!path.empty()) defaults.merge_patch(ReadSettingsFile(path));
    for (const std::string& text : assignments)
        AssignBelow(defaults, ParseSettingAssignment(text, source), 0, source);
    return defaults;
}

}  // namespace pipewall::detail
