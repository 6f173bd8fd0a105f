#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/settings.h"

namespace pipewall::test {

/// The message of the Error `load` throws; "" when it throws none.
template <typename Load>
std::string ErrorOf(Load load) {
    try {
        load();
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

inline std::string WriteFile(const std::filesystem::path& path, const std::string& text) {
    std::filesystem::create_directories(path.parent_path());
    std::ofstream(path) << text;
    return path.string();
}

/// `values` (key → JSON value) as `key=value` assignments.
inline std::vector<std::string> AssignmentsOf(const nlohmann::json& values) {
    std::vector<std::string> assignments;
    for (const auto& [key, value] : values.items()) assignments.push_back(key + "=" + value.dump());
    return assignments;
}

/// One command's settings are one grammar: `settings` lists every key of the JSON `print` makes,
/// each with help and the default printed; the printed defaults read back as a settings file give
/// them again; and `values` (key → JSON value) given as a file and as `key=value` load the same
/// params, holding those values. `load(path, assignments)` is the command's loader, `print(params)`
/// its JSON; `dir` takes the files.
template <typename Load, typename Print>
void ExpectOneGrammar(const std::vector<SettingInfo>& settings, Load load, Print print,
                      const nlohmann::json& values, const std::filesystem::path& dir) {
    const auto resolved = [&](const std::string& path, const std::vector<std::string>& set) {
        return nlohmann::json::parse(print(load(path, set)));
    };
    const nlohmann::json defaults = resolved("", {});
    std::set<std::string> keys;
    for (const SettingInfo& s : settings) {
        EXPECT_FALSE(s.help.empty()) << s.key;
        ASSERT_TRUE(defaults.contains(s.key)) << s.key;
        EXPECT_EQ(nlohmann::json::parse(s.default_json), defaults[s.key]) << s.key;
        keys.insert(s.key);
    }
    EXPECT_EQ(keys.size(), settings.size());
    EXPECT_EQ(keys.size(), defaults.size()) << defaults.dump();

    EXPECT_EQ(resolved(WriteFile(dir / "defaults.json", defaults.dump(2)), {}), defaults);

    const nlohmann::json from_set = resolved("", AssignmentsOf(values));
    EXPECT_EQ(resolved(WriteFile(dir / "values.json", values.dump()), {}), from_set);
    for (const auto& [key, value] : values.items()) EXPECT_EQ(from_set.at(key), value) << key;
}

}  // namespace pipewall::test
