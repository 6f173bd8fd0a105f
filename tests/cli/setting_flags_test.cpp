#include "setting_flags.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipewall/batch/batch_settings.h"
#include "pipewall/map/compare_settings.h"
#include "pipewall/stream/filter_sweep_settings.h"
#include "pipewall/stream/stream_settings.h"
#include "pipewall/sweep/sweep_settings.h"
#include "pipewall/synth/synth_settings.h"
#include "scratch_dir.h"
#include "settings_test_support.h"

namespace pipewall::cli {
namespace {

namespace fs = std::filesystem;

// The assignments `command_line` makes of `settings`' flags (and --config, --set).
std::vector<std::string> Parse(const std::vector<SettingInfo>& settings,
                               const std::string& command_line, std::string* file = nullptr) {
    CLI::App app;
    const CommandSettings flags(app, settings, "Settings JSON");
    app.parse(command_line);
    if (file) *file = flags.file();
    return flags.Assignments();
}

TEST(SettingFlags, EachKindOfSettingBecomesAnAssignment) {
    using Kind = SettingInfo::Kind;
    const std::vector<SettingInfo> settings = {
        {"count", "a number", "3", Kind::kValue, 1},
        {"word", "a word", "\"mm\"", Kind::kValue, 1},
        {"on", "a switch", "false", Kind::kSwitch, 1},
        {"axis", "three numbers", "[0.0,0.0,1.0]", Kind::kList, 3},
        {"many", "any numbers", "[1.0]", Kind::kList, 0},
        {"words", "words", "[]", Kind::kTextList, 0},
        {"unset", "a number or null", "null", Kind::kValue, 1}};
    EXPECT_EQ(Parse(settings,
                    "--count 4 --word 123 --on --axis 1,0,0 --many 3,2.5 --many 1 "
                    "--words a --words \"b c\" --unset 2"),
              (std::vector<std::string>{"count=4", "word=\"123\"", "on=true", "axis=[1,0,0]",
                                        "many=[3,2.5,1]", "words=[\"a\",\"b c\"]", "unset=2"}));
    // Three numbers also as three words; flags not given make no assignment.
    EXPECT_EQ(Parse(settings, "--axis 1 2 3"), (std::vector<std::string>{"axis=[1,2,3]"}));
    EXPECT_TRUE(Parse(settings, "").empty());
    EXPECT_THROW(Parse(settings, "--axis 1,2"), CLI::ParseError);
}

TEST(SettingFlags, SetComesAfterTheFlagsAndTheFileIsHandedOn) {
    const fs::path dir = test::ScratchDir("pipewall_setting_flags_test");
    fs::remove_all(dir);
    const std::string settings_file =
        test::WriteFile(dir / "filter_sweep.json", R"({"repeats": 7, "synthetic": 2})");
    std::string file;
    const std::vector<std::string> assignments = Parse(
        FilterSweepSettings(), "--set repeats=5 --repeats 2 --config " + settings_file, &file);
    EXPECT_EQ(assignments, (std::vector<std::string>{"repeats=2", "repeats=5"}));
    EXPECT_EQ(file, settings_file);
    const FilterSweepParams params = LoadFilterSweepParams(file, assignments);
    EXPECT_EQ(params.repeats, 5);
    EXPECT_EQ(params.synthetic, 2);
    EXPECT_THROW(Parse(FilterSweepSettings(), "--config " + (dir / "none.json").string()),
                 CLI::ParseError);
    fs::remove_all(dir);
}

// What a command's flags give is what the same keys give through --set.
template <typename Load, typename Print>
void ExpectFlagsAsSet(const std::vector<SettingInfo>& settings, Load load, Print print,
                      const std::string& flags, const nlohmann::json& values) {
    const nlohmann::json from_flags =
        nlohmann::json::parse(print(load("", Parse(settings, flags))));
    const nlohmann::json from_set =
        nlohmann::json::parse(print(load("", test::AssignmentsOf(values))));
    EXPECT_EQ(from_flags, from_set) << flags;
    for (const auto& [key, value] : values.items()) EXPECT_EQ(from_flags.at(key), value) << key;
}

TEST(SettingFlags, EveryCommandsFlagsSetItsKeys) {
    ExpectFlagsAsSet(
        SynthSettings(), LoadSynthParams, SynthParamsJson,
        "--noise 0.02 --pose-axis 1,0,0 --split-walls --units cm",
        {{"noise", 0.02}, {"pose_axis", {1.0, 0.0, 0.0}}, {"split_walls", true}, {"units", "cm"}});
    ExpectFlagsAsSet(CompareSettings(), LoadCompareParams, CompareParamsJson,
                     "--max-rmse 0.04 --max-abs 0.2 --max-missing 3",
                     {{"max_rmse", 0.04}, {"max_abs", 0.2}, {"max_missing", 3}});
    ExpectFlagsAsSet(BatchSettings(), LoadBatchParams, BatchParamsJson,
                     "--jobs 4 --memory-gib 14.4 --shard 1/3",
                     {{"jobs", 4}, {"memory_gib", 14.4}, {"shard", "1/3"}});
    ExpectFlagsAsSet(SweepSettings(), LoadSweepParams, SweepParamsJson,
                     "--voxels 3,1.5 --truth t.exr --crop-x 10,20 --crop-theta-deg 0,90 "
                     "--map-dx 0.5 --map-dtheta-deg 1",
                     {{"voxels", {3.0, 1.5}},
                      {"truth", "t.exr"},
                      {"crop_x", {10.0, 20.0}},
                      {"crop_theta_deg", {0.0, 90.0}},
                      {"map_dx", 0.5},
                      {"map_dtheta_deg", 1.0}});
    ExpectFlagsAsSet(FilterSweepSettings(), LoadFilterSweepParams, FilterSweepParamsJson,
                     "--synthetic 0 --repeats 1 --no-pcl --pcl-frames 2",
                     {{"synthetic", 0}, {"repeats", 1}, {"no_pcl", true}, {"pcl_frames", 2}});
    ExpectFlagsAsSet(StreamSendSettings(), LoadStreamSendParams, StreamSendParamsJson,
                     "--camera 3 --fps 15 --frames 10 --start-ns 1700000000000000000 "
                     "--filter passthrough:z:0:3000 --filter voxelgrid:5 --pcl "
                     "--codec points-zstd --translation 1 2 3 --yaw-deg -45 --behind catch-up "
                     "--clock-offset-ms -400 --connect ipc:///tmp/in",
                     {{"camera", 3},
                      {"fps", 15.0},
                      {"frames", 10},
                      {"start_ns", 1700000000000000000},
                      {"filter", {"passthrough:z:0:3000", "voxelgrid:5"}},
                      {"pcl", true},
                      {"codec", "points-zstd"},
                      {"translation", {1.0, 2.0, 3.0}},
                      {"yaw_deg", -45.0},
                      {"behind", "catch-up"},
                      {"clock_offset_ms", -400.0},
                      {"connect", "ipc:///tmp/in"}});
    ExpectFlagsAsSet(StreamMergeSettings(), LoadStreamMergeParams, StreamMergeParamsJson,
                     "--bind ipc:///tmp/in --cameras 2 --clock merger --max-pending-mb 64 "
                     "--publish ipc:///tmp/pub --write-every 5 --write-format pcd",
                     {{"bind", "ipc:///tmp/in"},
                      {"cameras", 2},
                      {"clock", "merger"},
                      {"max_pending_mb", 64.0},
                      {"publish", "ipc:///tmp/pub"},
                      {"write_every", 5},
                      {"write_format", "pcd"}});
    ExpectFlagsAsSet(
        StreamRecordSettings(), LoadStreamRecordParams, StreamRecordParamsJson,
        "--bind ipc:///tmp/in --instants 4 --idle-s 1 --wait-s 9",
        {{"bind", "ipc:///tmp/in"}, {"instants", 4}, {"idle_s", 1.0}, {"wait_s", 9.0}});
    ExpectFlagsAsSet(
        StreamReplaySettings(), LoadStreamReplayParams, StreamReplayParamsJson,
        "--connect ipc:///tmp/in --fps 10 --lead-s 0.1 --codec points-zstd",
        {{"connect", "ipc:///tmp/in"}, {"fps", 10.0}, {"lead_s", 0.1}, {"codec", "points-zstd"}});
}

}  // namespace
}  // namespace pipewall::cli
