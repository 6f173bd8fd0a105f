#include "pipewall/filters/filter_chain.h"

#include <gtest/gtest.h>

#include "filter_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

std::vector<FilterStage> PaperChain() {
    CropBoxParams crop;
    crop.min = Eigen::Vector3f(0, -300, -300);
    crop.max = Eigen::Vector3f(400, 300, 300);
    VoxelGridParams voxel;
    voxel.leaf_size = 1.0;
    return {MakeFilterStage(crop), MakeFilterStage(voxel), MakeFilterStage(RadiusOutlierParams{}),
            MakeFilterStage(StatisticalOutlierParams{})};
}

TEST(RunFilterChain, ReportsEveryStageAndEqualsTheFunctionsInSequence) {
    const PointCloud cloud = test::MakeNoisyPipe(150000, 17);
    const auto stages = PaperChain();
    const FilterChainResult result = RunFilterChain(cloud, stages);
    ASSERT_EQ(result.stages.size(), 4u);
    const char* types[] = {"filters.crop", "filters.voxelgrid", "filters.ror", "filters.sor"};
    for (std::size_t i = 0; i < 4; ++i) {
        EXPECT_EQ(result.stages[i].type, types[i]);
        EXPECT_GE(result.stages[i].seconds, 0.0);
        EXPECT_LE(result.stages[i].points_out, result.stages[i].points_in);
        if (i > 0) {
            EXPECT_EQ(result.stages[i].points_in, result.stages[i - 1].points_out);
        }
    }
    EXPECT_EQ(result.stages[0].points_in, cloud.size());
    EXPECT_EQ(result.stages[3].points_out, result.cloud.size());
    EXPECT_NE(result.stages[2].detail.find("auto"), std::string::npos);
    EXPECT_NE(result.stages[3].detail.find("mean_k="), std::string::npos);

    PointCloud expected = CropBox(cloud, std::get<CropBoxParams>(stages[0].params)).cloud;
    expected = VoxelDownsample(expected, std::get<VoxelGridParams>(stages[1].params)).cloud;
    expected = RemoveRadiusOutliers(expected, RadiusOutlierParams{}).cloud;
    expected = RemoveStatisticalOutliers(expected, StatisticalOutlierParams{}).cloud;
    EXPECT_EQ(result.cloud.points, expected.points);
}

TEST(RunFilterChain, EmptyChainReturnsInput) {
    const PointCloud cloud = test::MakeNoisyPipe(1000, 2);
    const FilterChainResult result = RunFilterChain(cloud, {});
    EXPECT_EQ(result.cloud.points, cloud.points);
    EXPECT_TRUE(result.stages.empty());
}

TEST(RunFilterChain, StageNamesAndDefaults) {
    for (const char* type :
         {"filters.crop", "filters.passthrough", "filters.voxelgrid", "filters.ror", "filters.sor"}) {
        const FilterStage stage = MakeDefaultFilterStage(type);
        EXPECT_EQ(stage.type, type);
        EXPECT_EQ(FilterTypeName(stage.params), type);
        EXPECT_NO_THROW(stage.Validate());
    }
    try {
        MakeDefaultFilterStage("filters.median");
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("got \"filters.median\""), std::string::npos);
    }
}

TEST(RunFilterChain, ValidatesBeforeRunning) {
    const PointCloud cloud = test::MakeNoisyPipe(1000, 2);
    FilterStage mismatched = MakeFilterStage(VoxelGridParams{});
    mismatched.type = "filters.ror";
    EXPECT_THROW(RunFilterChain(cloud, {mismatched}), ConfigError);
    VoxelGridParams bad;
    bad.leaf_size = 0.0;
    try {
        RunFilterChain(cloud, {MakeFilterStage(CropBoxParams{}), MakeFilterStage(bad)});
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "filters.voxelgrid: leaf_size must be > 0, got 0");
    }
    EXPECT_THROW(RunFilterChain(PointCloud{}, PaperChain()), InputError);
    // A crop that misses the cloud leaves the next stage nothing to work on.
    CropBoxParams away;
    away.min = Eigen::Vector3f::Constant(5000);
    away.max = Eigen::Vector3f::Constant(6000);
    EXPECT_THROW(RunFilterChain(cloud, {MakeFilterStage(away), MakeFilterStage(VoxelGridParams{})}),
                 InputError);
}

}  // namespace
}  // namespace pipewall
