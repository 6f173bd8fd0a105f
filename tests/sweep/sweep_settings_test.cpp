#include "pipewall/sweep/sweep_settings.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using test::ErrorOf;

TEST(SweepSettings, FilesAndAssignmentsAreOneGrammar) {
    const fs::path dir = test::ScratchDir("pipewall_sweep_settings_test");
    fs::remove_all(dir);
    test::ExpectOneGrammar(SweepSettings(), LoadSweepParams, SweepParamsJson,
                           {{"voxels", {3.0, 1.5}},
                            {"truth", "truth.exr"},
                            {"crop_x", {10.0, 20.0}},
                            {"crop_theta_deg", {0.0, 90.0}},
                            {"map_dx", 0.5},
                            {"map_dtheta_deg", 1.0}},
                           dir);
    fs::remove_all(dir);
    // The command line's flags, one per key.
    std::vector<std::string> keys;
    for (const SettingInfo& s : SweepSettings()) keys.push_back(s.key);
    EXPECT_EQ(keys, (std::vector<std::string>{"voxels", "truth", "crop_x", "crop_theta_deg",
                                              "map_dx", "map_dtheta_deg"}));
}

TEST(SweepSettings, AssignmentsSetTheParams) {
    const SweepParams p = LoadSweepParams(
        "", {"voxels=[2,1]", "crop_x=[5,15]", "map_dx=0.5", "map_dtheta_deg=2", "truth=t.exr"});
    EXPECT_EQ(p.voxels, (std::vector<double>{2.0, 1.0}));
    EXPECT_EQ(p.crop_x[0], 5.0);
    EXPECT_EQ(p.crop_x[1], 15.0);
    EXPECT_FALSE(p.NyquistGrid());
    EXPECT_EQ(p.map_dtheta_deg, 2.0);
    EXPECT_EQ(p.truth, "t.exr");
    // Unset, the whole map and a grid that follows v; written as null.
    const SweepParams defaults = LoadSweepParams("", {});
    EXPECT_TRUE(std::isnan(defaults.crop_x[0]));
    EXPECT_TRUE(defaults.NyquistGrid());
    const nlohmann::json json = nlohmann::json::parse(SweepParamsJson(defaults));
    EXPECT_TRUE(json.at("crop_x").is_null());
    EXPECT_TRUE(json.at("map_dx").is_null());
    EXPECT_EQ(json.at("crop_theta_deg"), nlohmann::json({126.0, 234.0}));
}

TEST(SweepSettings, BadAssignmentsNameTheKey) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadSweepParams("", {assignment}); });
    };
    EXPECT_EQ(error("voxel=[3]"), "sweep: unknown key \"voxel\"");
    EXPECT_EQ(error("voxels=3"), "sweep.voxels: must be a list of numbers, got 3");
    EXPECT_EQ(error("voxels=[3,\"a\"]"), "sweep.voxels: must be a list of numbers, got [3,\"a\"]");
    EXPECT_EQ(error("crop_x=[1]"), "sweep.crop_x: must be [min, max] or null, got [1]");
    EXPECT_EQ(error("crop_theta_deg=[1,2,3]"),
              "sweep.crop_theta_deg: must be [min, max], got [1,2,3]");
    EXPECT_EQ(error("map_dx=fine"), "sweep.map_dx: must be a number or null, got \"fine\"");
    EXPECT_EQ(error("voxels=[]"), "sweep: voxels must list at least one value, got none");
    EXPECT_EQ(error("map_dx=1"),
              "sweep: map_dx and map_dtheta_deg fix the grid together (neither: it follows v), "
              "got map_dx 1, map_dtheta_deg nan");
    EXPECT_EQ(
        error("crop_theta_deg=[200,100]"),
        "sweep: crop_theta_deg must be [min, max] with 0 <= min < max <= 360, got [200, 100]");
}

TEST(SweepSettings, SetSplitsSweepKeysFromThePipelines) {
    const SplitSettingAssignments split = SplitAssignments(
        {"map.dx=1", "sweep.voxels=[3,2]", "sweepish=1", "sweep.truth=t"}, "sweep.");
    EXPECT_EQ(split.own, (std::vector<std::string>{"voxels=[3,2]", "truth=t"}));
    EXPECT_EQ(split.others, (std::vector<std::string>{"map.dx=1", "sweepish=1"}));
}

}  // namespace
}  // namespace pipewall
