#include "pipewall/synth/synth_settings.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

using test::ErrorOf;
using test::WriteFile;

TEST(SynthSettings, EveryFieldIsASettingWithHelpAndItsDefault) {
    const std::vector<SettingInfo> settings = SynthSettings();
    const fs::path dir = test::ScratchDir("synth_settings_grammar");
    test::ExpectOneGrammar(settings, LoadSynthParams, SynthParamsJson,
                           {{"length", 150.0}, {"units", "m"}, {"split_walls", true},
                            {"pose_axis", {0.0, 1.0, 0.0}}, {"seed", 7}},
                           dir);
    fs::remove_all(dir);
    // SynthParams has 38 fields; a field missing from its Visit would be neither written nor read.
    EXPECT_EQ(settings.size(), 38u);

    const auto find = [&](const std::string& key) {
        for (const SettingInfo& s : settings)
            if (s.key == key) return s;
        ADD_FAILURE() << key;
        return SettingInfo{};
    };
    EXPECT_EQ(find("length").default_json, "200.0");
    EXPECT_EQ(find("units").default_json, "\"mm\"");
    EXPECT_EQ(find("split_walls").kind, SettingInfo::Kind::kSwitch);
    EXPECT_EQ(find("pose_axis").kind, SettingInfo::Kind::kList);
    EXPECT_EQ(find("pose_axis").arity, 3);
    EXPECT_EQ(find("seed").kind, SettingInfo::Kind::kValue);
}

TEST(SynthSettings, AssignmentsSetTheFieldsTheyName) {
    const SynthParams p = LoadSynthParams(
        "", {"length=150", "seed=9", "points=12345", "pose_axis=[1,0,0]", "pose_angle_deg=30",
             "pose_translation=[1000,-20,5]", "units=m", "split_walls=true", "ovality=-0.01"});
    EXPECT_EQ(p.length, 150.0);
    EXPECT_EQ(p.seed, 9u);
    EXPECT_EQ(p.points, 12345);
    EXPECT_EQ(p.pose_axis, Eigen::Vector3d(1, 0, 0));
    EXPECT_EQ(p.pose_angle_deg, 30.0);
    EXPECT_EQ(p.pose_translation, Eigen::Vector3d(1000, -20, 5));
    EXPECT_EQ(p.units, LengthUnit::kMetre);
    EXPECT_TRUE(p.split_walls);
    EXPECT_EQ(p.ovality, -0.01);
    // Untouched fields keep the struct's defaults.
    EXPECT_EQ(p.wall, SynthParams{}.wall);
    EXPECT_EQ(p.holes, SynthParams{}.holes);
    // Written and read back: the same settings.
    EXPECT_EQ(SynthParamsJson(LoadSynthParams("", {})), SynthParamsJson(SynthParams{}));
}

TEST(SynthSettings, BadAssignmentsNameTheKeyAndTheCause) {
    const auto error = [](const std::string& assignment) {
        return ErrorOf([&] { LoadSynthParams("", {assignment}); });
    };
    EXPECT_EQ(error("lenght=3"), "synth: unknown key \"lenght\"");
    EXPECT_EQ(error("noise=abc"), "synth.noise: must be a number, got \"abc\"");
    EXPECT_EQ(error("holes=2.5"), "synth.holes: must be an integer, got 2.5");
    EXPECT_EQ(error("split_walls=1"), "synth.split_walls: must be true or false, got 1");
    EXPECT_EQ(error("units=km"), "synth.units: must be one of mm, cm, m, in, got \"km\"");
    EXPECT_EQ(error("pose_axis=1,0,0"), "synth.pose_axis: must be [x, y, z], got \"1,0,0\"");
    EXPECT_EQ(error("seed=-1").rfind("synth.seed: must be an integer in [0, ", 0), 0u);
    EXPECT_EQ(error("length=-5"), "synth: length must be > 0, got -5");
    EXPECT_EQ(error("length"), "synth: --set expects key=value, got \"length\"");
}

TEST(SynthSettings, AFileIsPatchedByTheAssignmentsInOrder) {
    const fs::path dir = test::ScratchDir("pipewall_synth_settings_test");
    fs::remove_all(dir);
    const std::string file =
        WriteFile(dir / "held_out.json", R"({"noise": 0.1, "seed": 4, // comments are allowed
                                             "density_ratio": 5})");
    const SynthParams p = LoadSynthParams(file, {"noise=0.02", "noise=0.03"});
    EXPECT_EQ(p.noise, 0.03);
    EXPECT_EQ(p.seed, 4u);
    EXPECT_EQ(p.density_ratio, 5.0);

    const std::string bad = WriteFile(dir / "bad.json", R"({"noise": "x"})");
    EXPECT_EQ(ErrorOf([&] { LoadSynthParams(bad, {}); }),
              bad + ": synth.noise: must be a number, got \"x\"");
    const std::string invalid = WriteFile(dir / "invalid.json", R"({"wall": 400})");
    EXPECT_EQ(ErrorOf([&] { LoadSynthParams(invalid, {}); }),
              invalid + ": synth: wall must be > 0 and < outer_radius, got 400");
    const std::string list = WriteFile(dir / "list.json", "[1, 2]");
    EXPECT_EQ(ErrorOf([&] { LoadSynthParams(list, {}); }), list + ": top level must be an object");
    EXPECT_EQ(ErrorOf([&] { LoadSynthParams((dir / "missing.json").string(), {}); }),
              (dir / "missing.json").string() + ": cannot open config file");
    fs::remove_all(dir);
}

}  // namespace
}  // namespace pipewall
