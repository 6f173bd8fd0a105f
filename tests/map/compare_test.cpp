#include "pipewall/map/compare.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"

namespace pipewall {
namespace {

ThicknessMap Map(const std::vector<float>& values, int n_x, int n_theta) {
    ThicknessMap m;
    m.grid = MapGrid{1.0, 0.5, n_x, n_theta};
    m.thickness = values;
    return m;
}

TEST(CompareMaps, HandComputedStatistics) {
    // 2 x 3 maps. A: 10 10 10 / 10 10 NaN.  B: 11 9 10.5 / NaN 10 12.
    // Both finite at 4 pixels: differences +1, -1, +0.5, 0.
    const ThicknessMap a = Map({10, 10, 10, 10, 10, NAN}, 2, 3);
    const ThicknessMap b = Map({11, 9, 10.5f, NAN, 10, 12}, 2, 3);
    const MapComparison c = CompareMaps(a, b);
    const CompareStats& s = c.stats;
    EXPECT_EQ(s.pixels, 6u);
    EXPECT_DOUBLE_EQ(s.coverage_a, 5.0 / 6.0);
    EXPECT_DOUBLE_EQ(s.coverage_b, 5.0 / 6.0);
    EXPECT_DOUBLE_EQ(s.coverage_both, 4.0 / 6.0);
    EXPECT_EQ(s.missing_in_b, 1u);
    EXPECT_EQ(s.missing_in_a, 1u);
    EXPECT_EQ(s.b_finite_in_a_holes, 0u);
    EXPECT_DOUBLE_EQ(s.bias, 0.5 / 4.0);
    EXPECT_DOUBLE_EQ(s.rmse, std::sqrt((1 + 1 + 0.25 + 0) / 4.0));
    EXPECT_DOUBLE_EQ(s.mean_abs, 2.5 / 4.0);
    EXPECT_DOUBLE_EQ(s.max_abs, 1.0);
    // Nearest rank: ceil(0.95 * 4) = 4th smallest of {0, 0.5, 1, 1}.
    EXPECT_DOUBLE_EQ(s.p95_abs, 1.0);
    EXPECT_DOUBLE_EQ(s.p99_abs, 1.0);

    ASSERT_EQ(c.difference.grid, a.grid);
    const std::vector<float> expected = {1, -1, 0.5f, NAN, 0, NAN};
    for (std::size_t p = 0; p < expected.size(); ++p) {
        if (std::isnan(expected[p])) {
            EXPECT_TRUE(std::isnan(c.difference.thickness[p])) << p;
        } else {
            EXPECT_FLOAT_EQ(c.difference.thickness[p], expected[p]) << p;
        }
    }
}

TEST(CompareMaps, PercentilesByNearestRank) {
    // |B - A| = 1 .. 100: nearest-rank p95 = 95, p99 = 99.
    std::vector<float> av(100, 0.0f);
    std::vector<float> bv(100);
    for (int k = 0; k < 100; ++k) bv[k] = static_cast<float>(100 - k) * (k % 2 ? -1.0f : 1.0f);
    const CompareStats s = CompareMaps(Map(av, 10, 10), Map(bv, 10, 10)).stats;
    EXPECT_DOUBLE_EQ(s.p95_abs, 95.0);
    EXPECT_DOUBLE_EQ(s.p99_abs, 99.0);
    EXPECT_DOUBLE_EQ(s.max_abs, 100.0);
    EXPECT_DOUBLE_EQ(s.mean_abs, 50.5);
}

TEST(CompareMaps, HoleMaskOfAExcludedFromMissingAndCounted) {
    // A is synth truth: finite everywhere, with a known hole at pixels 1 and 2.
    ThicknessMap a = Map({5, 5, 5, 5}, 1, 4);
    a.hole_mask = {0, 1, 1, 0};
    // B: missing at pixel 1 (expected, it is a hole) and 3 (a real miss); pixel 2 was invented.
    const ThicknessMap b = Map({5, NAN, 6, NAN}, 1, 4);
    const CompareStats s = CompareMaps(a, b).stats;
    EXPECT_EQ(s.missing_in_b, 1u);
    EXPECT_EQ(s.b_finite_in_a_holes, 1u);
    EXPECT_EQ(s.missing_in_a, 0u);
}

TEST(CompareMaps, FilledMasksCarriedIntoDifference) {
    ThicknessMap a = Map({1, 2}, 1, 2);
    ThicknessMap b = Map({1, 2}, 1, 2);
    b.filled = {0, 1};
    const MapComparison c = CompareMaps(a, b);
    EXPECT_EQ(c.difference.filled, (std::vector<std::uint8_t>{0, 1}));
}

TEST(CompareMaps, NoOverlapGivesUndefinedErrors) {
    const CompareStats s = CompareMaps(Map({1, NAN}, 1, 2), Map({NAN, 1}, 1, 2)).stats;
    EXPECT_EQ(s.coverage_both, 0.0);
    EXPECT_TRUE(std::isnan(s.rmse));
    EXPECT_TRUE(std::isnan(s.p99_abs));
}

TEST(CompareMaps, ReportJsonCarriesTheGridAndNullForUndefinedErrors) {
    // MapGrid{x_start 1, dx 0.5, n_x 1, n_theta 2}: dtheta = 180 degrees.
    const std::string grid = FormatMapGridJson(Map({1, NAN}, 1, 2).grid);
    EXPECT_EQ(grid, R"({"dtheta_deg":180.0,"dx":0.5,"n_theta":2,"n_x":1,"x_start":1.0})");
    const std::string stats =
        FormatCompareStatsJson(CompareMaps(Map({1, NAN}, 1, 2), Map({NAN, 1}, 1, 2)).stats);
    EXPECT_NE(stats.find(R"("rmse":null)"), std::string::npos) << stats;
    EXPECT_NE(stats.find(R"("coverage_both":0.0)"), std::string::npos) << stats;
}

TEST(CompareMaps, GridMismatchNamesBothGrids) {
    ThicknessMap a = Map({1, 2, 3, 4}, 2, 2);
    ThicknessMap b = Map({1, 2, 3, 4}, 1, 4);
    try {
        CompareMaps(a, b);
        FAIL() << "no throw";
    } catch (const InputError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("n_x=2 n_theta=2"), std::string::npos) << what;
        EXPECT_NE(what.find("n_x=1 n_theta=4"), std::string::npos) << what;
    }
    b = Map({1, 2, 3, 4}, 2, 2);
    b.grid.dx = 0.25;
    EXPECT_THROW(CompareMaps(a, b), InputError);
    EXPECT_THROW(CompareMaps(ThicknessMap{}, a), InputError);
}

}  // namespace
}  // namespace pipewall
