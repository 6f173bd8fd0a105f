#include "pipewall/filters/crop_box.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "filter_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

std::vector<std::uint32_t> RecountInside(const PointCloud& cloud, const CropBoxParams& p) {
    std::vector<std::uint32_t> kept;
    for (std::uint32_t i = 0; i < cloud.size(); ++i) {
        const auto& q = cloud.points[i];
        bool inside = true;
        for (int a = 0; a < 3; ++a) inside = inside && q[a] >= p.min[a] && q[a] <= p.max[a];
        if (inside != p.negative) kept.push_back(i);
    }
    return kept;
}

TEST(CropBox, MatchesDirectRecountOnPipe) {
    const PointCloud cloud = test::MakeNoisyPipe(50000, 7);
    CropBoxParams params;
    params.min = Eigen::Vector3f(0.0f, -290.0f, -290.0f);
    params.max = Eigen::Vector3f(400.0f, 290.0f, 290.0f);
    const FilterResult result = CropBox(cloud, params);
    const auto expected = RecountInside(cloud, params);
    EXPECT_EQ(result.kept_indices, expected);
    EXPECT_EQ(result.points_in, cloud.size());
    EXPECT_EQ(result.points_out, expected.size());
    ASSERT_EQ(result.cloud.size(), expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
        EXPECT_EQ(result.cloud.points[i], cloud.points[expected[i]]);
    }
    // The box holds the whole wall but cuts some of the artefacts.
    EXPECT_GT(result.points_out, 50000u - 50u);
    EXPECT_LT(result.points_out, cloud.size());

    params.negative = true;
    const FilterResult outside = CropBox(cloud, params);
    EXPECT_EQ(outside.kept_indices, RecountInside(cloud, params));
    EXPECT_EQ(outside.points_out + result.points_out, cloud.size());
}

TEST(CropBox, BoundsAreInclusiveAndNormalsFollow) {
    PointCloud cloud;
    cloud.points = {{0, 0, 0}, {1, 1, 1}, {1.0001f, 0, 0}, {-1, -1, -1}};
    cloud.normals = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 0}};
    CropBoxParams params;
    params.min = Eigen::Vector3f(-1, -1, -1);
    params.max = Eigen::Vector3f(1, 1, 1);
    const FilterResult result = CropBox(cloud, params);
    EXPECT_EQ(result.kept_indices, (std::vector<std::uint32_t>{0, 1, 3}));
    ASSERT_TRUE(result.cloud.has_normals());
    EXPECT_EQ(result.cloud.normals[1], Eigen::Vector3f(0, 1, 0));
}

TEST(CropBox, RejectsInvalidBoxAndInput) {
    CropBoxParams params;
    params.min.y() = 5.0f;
    params.max.y() = 4.0f;
    try {
        params.Validate();
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("filters.crop: min.y"), std::string::npos) << e.what();
    }
    EXPECT_THROW(CropBox(PointCloud{}, CropBoxParams{}), InputError);
    PointCloud nan_cloud;
    nan_cloud.points = {{0, 0, 0}, {std::numeric_limits<float>::quiet_NaN(), 0, 0}};
    try {
        CropBox(nan_cloud, CropBoxParams{});
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("filters.crop: point 1"), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace pipewall
