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

TEST_F(ConfigFile, FileValuesApplyAndOverridesWin) {
    const std::string path = Write(R"({"map": {"dx": 1.0, "x_start": 5}, "hole_filling": {"max_diameter": 4}})");
    const PipelineConfig config = LoadPipelineConfig(path, {"map.dx=2"});
    EXPECT_DOUBLE_EQ(config.map.dx, 2.0);
    EXPECT_DOUBLE_EQ(config.map.x_start, 5.0);
    EXPECT_DOUBLE_EQ(config.hole_filling.params.max_diameter, 4.0);
}

TEST_F(ConfigFile, UnknownKeyIsAnErrorNamingFileAndKey) {
    const std::string path = Write(R"({"map": {"dxx": 1.0}})");
    const std::string message = MessageOf([&] { LoadPipelineConfig(path, {}); });
    EXPECT_NE(message.find(path), std::string::npos) << message;
    EXPECT_NE(message.find("dxx"), std::string::npos) << message;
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

TEST(PipelineConfig, DefaultedConfigRoundTripsThroughJson) {
    const PipelineConfig config = LoadPipelineConfig("", {"map.dx=0.75"});
    const std::string json = PipelineConfigJson(config);
    EXPECT_NE(json.find("\"dx\": 0.75"), std::string::npos) << json;
    EXPECT_NE(json.find("\"dtheta_deg\": null"), std::string::npos) << json;
}

}  // namespace
}  // namespace pipewall
