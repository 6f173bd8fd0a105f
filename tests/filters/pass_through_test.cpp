#include "pipewall/filters/pass_through.h"

#include <gtest/gtest.h>

#include <cmath>

#include "filter_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

double Value(const Eigen::Vector3f& p, PassThroughField field) {
    switch (field) {
        case PassThroughField::kX: return p.x();
        case PassThroughField::kY: return p.y();
        case PassThroughField::kZ: return p.z();
        case PassThroughField::kRadius: return std::sqrt(double(p.y()) * p.y() + double(p.z()) * p.z());
    }
    return 0.0;
}

class PassThroughFields : public ::testing::TestWithParam<PassThroughField> {};

TEST_P(PassThroughFields, MatchesDirectRecountOnPipe) {
    const PointCloud cloud = test::MakeNoisyPipe(40000, 11);
    PassThroughParams params;
    params.field = GetParam();
    params.min = params.field == PassThroughField::kRadius ? 274.5 : 10.0;
    params.max = params.field == PassThroughField::kRadius ? 275.5 : 200.0;
    for (bool negative : {false, true}) {
        params.negative = negative;
        std::vector<std::uint32_t> expected;
        for (std::uint32_t i = 0; i < cloud.size(); ++i) {
            const double v = Value(cloud.points[i], params.field);
            if ((v >= params.min && v <= params.max) != negative) expected.push_back(i);
        }
        const FilterResult result = PassThrough(cloud, params);
        EXPECT_EQ(result.kept_indices, expected);
        EXPECT_EQ(result.points_out, expected.size());
        EXPECT_GT(expected.size(), 200u);
    }
}

INSTANTIATE_TEST_SUITE_P(AllFields, PassThroughFields,
                         ::testing::Values(PassThroughField::kX, PassThroughField::kY,
                                           PassThroughField::kZ, PassThroughField::kRadius));

TEST(PassThrough, RadiusBandKeepsTheWallOnly) {
    const PointCloud cloud = test::MakeNoisyPipe(20000, 3);
    PassThroughParams params;
    params.field = PassThroughField::kRadius;
    params.min = 274.0;  // 5 sigma of the 0.2 mm wall noise
    params.max = 276.0;
    const FilterResult result = PassThrough(cloud, params);
    EXPECT_GE(result.points_out, 20000u);
    EXPECT_LT(result.points_out, 20000u + 20u);
}

TEST(PassThrough, RejectsInvertedRange) {
    PassThroughParams params;
    params.min = 3.0;
    params.max = 2.0;
    try {
        PassThrough(test::MakeNoisyPipe(100, 1), params);
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("filters.passthrough: min must be <= max"),
                  std::string::npos)
            << e.what();
    }
    EXPECT_THROW(PassThrough(PointCloud{}, PassThroughParams{}), InputError);
}

}  // namespace
}  // namespace pipewall
