#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "pipewall/error.h"
#include "pipewall/pipeline/pipeline.h"
#include "scratch_dir.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;

class ConfigFile : public ::testing::Test {
   protected:
    void SetUp() override {
        dir_ = test::ScratchDir("pipewall_config_test");
        fs::create_directories(dir_);
    }
    void TearDown() override { fs::remove_all(dir_); }

    std::string Write(const std::string& text) {
        const std::string path = (dir_ / "pipeline.json").string();
        std::ofstream(path) << text;
        return path;
    }

    fs::path dir_;
};

std::string MessageOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

TEST(PipelineConfig, DefaultsDeriveTheGridFromTheData) {
    const PipelineConfig config = LoadPipelineConfig("", {});
    EXPECT_TRUE(std::isnan(config.map.dx));
    EXPECT_TRUE(std::isnan(config.map.dtheta_deg));
    EXPECT_TRUE(config.hole_filling.enabled);
    EXPECT_DOUBLE_EQ(config.hole_filling.params.max_diameter, 10.0);
}

TEST(PipelineConfig, OverridesSetNestedKeysWithJsonValues) {
    const PipelineConfig config =
        LoadPipelineConfig("", {"map.dx=0.25", "map.dtheta_deg=0.5", "hole_filling.enabled=false"});
    EXPECT_DOUBLE_EQ(config.map.dx, 0.25);
    EXPECT_DOUBLE_EQ(config.map.dtheta_deg, 0.5);
    EXPECT_FALSE(config.hole_filling.enabled);
}

// A value that is not UTF-8 (fuzz/regressions/pipeline_json) is named in the error, its bad
// bytes as U+FFFD, instead of nlohmann throwing while the message is worded.
TEST(PipelineConfig, AValueThatIsNotUtf8IsAConfigError) {
    try {
        LoadPipelineConfig("", {"map.dx=m[\x9f"});
        FAIL() << "accepted";
    } catch (const ConfigError& e) {
        EXPECT_EQ(std::string(e.what()), "config.map.dx: must be a number or null, got \"m[\xEF\xBF\xBD\"");
    }
}

TEST_F(ConfigFile, FileValuesApplyAndOverridesWin) {
    const std::string path = Write(R"({"map": {"dx": 1.0, "x_min": 5}, "hole_filling": {"max_diameter": 4}})");
    const PipelineConfig config = LoadPipelineConfig(path, {"map.dx=2"});
    EXPECT_DOUBLE_EQ(config.map.dx, 2.0);
    EXPECT_DOUBLE_EQ(config.map.x_min, 5.0);
    EXPECT_DOUBLE_EQ(config.hole_filling.params.max_diameter, 4.0);
}

// Issue 13: a stage written without its keys got the structs' defaults (leaf 1.0, m = 2), not
// the documented ones (leaf 1.2, m = 5).
TEST_F(ConfigFile, AStageWithoutKeysGetsTheDocumentedDefaults) {
    const std::string path =
        Write(R"({"filters": [{"type": "filters.voxelgrid"}, {"type": "filters.sor"}]})");
    const PipelineConfig config = LoadPipelineConfig(path, {});
    ASSERT_EQ(config.filters.size(), 2u);
    EXPECT_DOUBLE_EQ(std::get<VoxelGridParams>(config.filters[0].params).leaf_size, 1.2);
    EXPECT_DOUBLE_EQ(std::get<StatisticalOutlierParams>(config.filters[1].params).multiplier, 5.0);
    const PipelineConfig defaults = LoadPipelineConfig("", {});
    EXPECT_DOUBLE_EQ(std::get<VoxelGridParams>(defaults.filters.at(0).params).leaf_size, 1.2);
}

TEST_F(ConfigFile, UnknownKeyIsAnErrorNamingFileAndKey) {
    const std::string path = Write(R"({"map": {"dxx": 1.0}})");
    const std::string message = MessageOf([&] { LoadPipelineConfig(path, {}); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("dxx"), std::string::npos) << message;
}

// Issue 16: map.x_start was the slices' lower bound while the EXR header's and summary.json's
// x_start is the first row's centre, dx/2 apart; the bounds are map.x_min / map.x_max now, and an
// old key is refused with what it became, not read as an unknown key or under its old meaning.
TEST_F(ConfigFile, TheRenamedMapBoundsAreRefusedWithTheirNewNames) {
    const std::string start =
        " map.x_start was renamed map.x_min (the lower x bound of the slices, mm; pipewall:x_start "
        "in the EXR header and grid.x_start in summary.json are the first row's centre)";
    const std::string end =
        " map.x_end was renamed map.x_max (the upper x bound of the slices, mm)";
    const std::string path = Write(R"({"map": {"x_start": 0, "x_end": 60}})");
    EXPECT_THROW(LoadPipelineConfig(path, {}), ConfigError);
    EXPECT_EQ(MessageOf([&] { LoadPipelineConfig(path, {}); }), path + ":" + start);
    EXPECT_EQ(MessageOf([] { LoadPipelineConfig("", {"map.x_start=0"}); }), "config:" + start);
    EXPECT_EQ(MessageOf([] { LoadPipelineConfig("", {"map.x_end=60"}); }), "config:" + end);
    // Even set to null (derive from the data), which would mean the same under either name.
    EXPECT_EQ(MessageOf([] { LoadPipelineConfig("", {"map.x_end=null"}); }), "config:" + end);
    const std::string renamed = Write(R"({"map": {"x_min": 0, "x_max": 60}})");
    const PipelineConfig config = LoadPipelineConfig(renamed, {"map.x_max=50"});
    EXPECT_DOUBLE_EQ(config.map.x_min, 0.0);
    EXPECT_DOUBLE_EQ(config.map.x_max, 50.0);
    EXPECT_EQ(MessageOf([] { LoadPipelineConfig("", {"map.x_min=5", "map.x_max=5"}); }),
              "config: map.x_max: must be > map.x_min (5.000000), got 5.000000");
    const std::string printed = PipelineConfigJson(LoadPipelineConfig("", {}));
    EXPECT_NE(printed.find("\"x_min\": null"), std::string::npos) << printed;
    EXPECT_EQ(printed.find("x_start"), std::string::npos) << printed;
}

TEST_F(ConfigFile, MalformedJsonIsAnError) {
    const std::string path = Write(R"({"map": {"dx": 1.0,)");
    EXPECT_THROW(LoadPipelineConfig(path, {}), ConfigError);
}

TEST(PipelineConfig, WrongTypeAndRangeNameTheKey) {
    EXPECT_NE(MessageOf([] { LoadPipelineConfig("", {"map.dx=\"wide\""}); }).find("map.dx"),
              std::string::npos);
    EXPECT_NE(MessageOf([] { LoadPipelineConfig("", {"map.dx=-1"}); }).find("map.dx"),
              std::string::npos);
    EXPECT_NE(MessageOf([] { LoadPipelineConfig("", {"map.dtheta_deg=400"}); }).find("dtheta_deg"),
              std::string::npos);
    EXPECT_THROW(LoadPipelineConfig("", {"novalue"}), ConfigError);
    EXPECT_THROW(LoadPipelineConfig("", {"nosuchsection.key=1"}), ConfigError);
}

// Issue 13: `--set filters.voxelgrid=1` ended in nlohmann's type_error 305 (exit 2); a key
// below a value ended the same way.
TEST(PipelineConfig, OverridesOfAStageOrBelowAValueAreConfigErrors) {
    const std::string stage = MessageOf([] { LoadPipelineConfig("", {"filters.voxelgrid=1"}); });
    EXPECT_NE(stage.find("config: --set filters.voxelgrid: name a key of the stage, as in "
                         "filters.voxelgrid.<key>=value, got 1"),
              std::string::npos)
        << stage;
    const std::string below =
        MessageOf([] { LoadPipelineConfig("", {"filters.voxelgrid.leaf_size.x=1"}); });
    EXPECT_NE(below.find("--set filters.voxelgrid.leaf_size.x: leaf_size is not an object, got 1.2"),
              std::string::npos)
        << below;
    const std::string section = MessageOf([] { LoadPipelineConfig("", {"map.dx.step=1"}); });
    EXPECT_NE(section.find("--set map.dx.step: dx is not an object, got null"), std::string::npos)
        << section;
    EXPECT_THROW(LoadPipelineConfig("", {"filters.voxelgrid=1"}), ConfigError);
}

// Issue 13: integers were narrowed silently (4294967297 read as 1) and a bool passed for a number.
TEST(PipelineConfig, IntegersOutOfRangeAndBoolsForNumbersAreRefused) {
    const std::string narrowed =
        MessageOf([] { LoadPipelineConfig("", {"reconstruction.grid_resolution=4294967297"}); });
    EXPECT_NE(narrowed.find("reconstruction.grid_resolution: must be an integer in [-2147483648, "
                            "2147483647], got 4294967297"),
              std::string::npos)
        << narrowed;
    const std::string negative =
        MessageOf([] { LoadPipelineConfig("", {"filters.ror.min_neighbors=-3000000000"}); });
    EXPECT_NE(negative.find("min_neighbors: must be an integer in"), std::string::npos) << negative;
    const std::string boolean =
        MessageOf([] { LoadPipelineConfig("", {"filters.voxelgrid.leaf_size=true"}); });
    EXPECT_NE(boolean.find("(filters.voxelgrid).leaf_size: must be a number, got true"),
              std::string::npos)
        << boolean;
    const std::string number = MessageOf([] { LoadPipelineConfig("", {"output.png=1"}); });
    EXPECT_NE(number.find("output.png: must be true or false, got 1"), std::string::npos) << number;
    const std::string fraction =
        MessageOf([] { LoadPipelineConfig("", {"reconstruction.grid_resolution=2.5"}); });
    EXPECT_NE(fraction.find("grid_resolution: must be an integer, got 2.5"), std::string::npos)
        << fraction;
    EXPECT_EQ(LoadPipelineConfig("", {"reconstruction.grid_resolution=300"})
                  .reconstruction.grid_resolution,
              300);
}

TEST(PipelineConfig, UpsamplingIsOffAndAbsurdSpacingsAreRefusedAtOnce) {
    const PipelineConfig config = LoadPipelineConfig("", {});
    EXPECT_FALSE(config.output.upsampled_points);
    EXPECT_TRUE(std::isnan(config.upsampling.spacing));
    const std::string tiny = MessageOf([] { LoadPipelineConfig("", {"upsampling.spacing=1e-9"}); });
    EXPECT_NE(tiny.find("upsampling.spacing"), std::string::npos) << tiny;
    EXPECT_NE(MessageOf([] { LoadPipelineConfig("", {"upsampling.factor=0"}); }).find("factor"),
              std::string::npos);
    EXPECT_NE(MessageOf([] {
                  LoadPipelineConfig("", {"upsampling.grid_resolution=-5"});
              }).find("upsampling.grid_resolution"),
              std::string::npos);
    EXPECT_NE(MessageOf([] { LoadPipelineConfig("", {"upsampling.spacingg=1"}); }).find("spacingg"),
              std::string::npos);
    const PipelineConfig set =
        LoadPipelineConfig("", {"upsampling.spacing=0.3", "output.upsampled_points=true"});
    EXPECT_DOUBLE_EQ(set.upsampling.spacing, 0.3);
    EXPECT_TRUE(set.output.upsampled_points);
}

TEST(PipelineConfig, MeshToleranceIsOffByDefaultAndNeverNegative) {
    EXPECT_EQ(LoadPipelineConfig("", {}).output.mesh_tolerance, 0.0);
    EXPECT_EQ(LoadPipelineConfig("", {"output.mesh_tolerance=0.05"}).output.mesh_tolerance, 0.05);
    const std::string negative =
        MessageOf([] { LoadPipelineConfig("", {"output.mesh_tolerance=-0.1"}); });
    EXPECT_NE(negative.find("output.mesh_tolerance: must be a finite number >= 0, got -0.1"),
              std::string::npos)
        << negative;
    PipelineConfig config;
    config.output.mesh_tolerance = std::nan("");
    EXPECT_NE(MessageOf([&] { config.Validate(); }).find("output.mesh_tolerance"), std::string::npos);
}

TEST(PipelineConfig, OctreeHitIsThePapersVoxelCentreByDefault) {
    EXPECT_EQ(LoadPipelineConfig("", {}).measurement.octree_hit, OctreeHit::kVoxelCentre);
    const PipelineConfig surface = LoadPipelineConfig("", {"measurement.octree_hit=\"surface\""});
    EXPECT_EQ(surface.measurement.octree_hit, OctreeHit::kSurface);
    const std::string defaults = PipelineConfigJson(LoadPipelineConfig("", {}));
    EXPECT_NE(defaults.find("\"octree_hit\": \"voxel_centre\""), std::string::npos);
    const std::string bad =
        MessageOf([] { LoadPipelineConfig("", {"measurement.octree_hit=\"centre\""}); });
    EXPECT_NE(bad.find("measurement.octree_hit"), std::string::npos) << bad;
    EXPECT_NE(bad.find("centre"), std::string::npos) << bad;
}

TEST(PipelineConfig, DefaultedConfigRoundTripsThroughJson) {
    const PipelineConfig config = LoadPipelineConfig("", {"map.dx=0.75"});
    const std::string json = PipelineConfigJson(config);
    EXPECT_NE(json.find("\"dx\": 0.75"), std::string::npos) << json;
    EXPECT_NE(json.find("\"dtheta_deg\": null"), std::string::npos) << json;
}

}  // namespace
}  // namespace pipewall
