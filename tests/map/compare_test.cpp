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

TEST(DifferenceColourRange, P99OfAbsDifferenceOrTheMaximumWhenThatIsZero) {
    // 200 common pixels: 198 differ by -0.25 or +0.25, two border spikes by 5 and -5. Nearest
    // rank: the 198th smallest |B - A| is 0.25, so the spikes saturate instead of setting ±5.
    const std::vector<float> a(200, 10.0f);
    std::vector<float> b(200);
    for (int k = 0; k < 200; ++k) b[k] = k % 2 ? 9.75f : 10.25f;
    b[0] = 15.0f;
    b[199] = 5.0f;
    EXPECT_DOUBLE_EQ(DifferenceColourRange(CompareMaps(Map(a, 20, 10), Map(b, 20, 10)).stats), 0.25);

    // One pixel in 200 differs: p99 is 0, the maximum shows it.
    std::vector<float> edited = a;
    edited[57] = 10.5f;
    EXPECT_DOUBLE_EQ(
        DifferenceColourRange(CompareMaps(Map(a, 20, 10), Map(edited, 20, 10)).stats), 0.5);

    EXPECT_EQ(DifferenceColourRange(CompareMaps(Map(a, 20, 10), Map(a, 20, 10)).stats), 0.0);
    EXPECT_TRUE(std::isnan(DifferenceColourRange(
        CompareMaps(Map({1, NAN}, 1, 2), Map({NAN, 1}, 1, 2)).stats)));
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

// Truth radii r_in = 50 + 0.1 x, r_out = 56 + cos θ on a 1 mm × 10° grid over x in [0, 10]:
// linear in x, so bilinear sampling is off only by the cos θ chord between columns.
ThicknessMap RadiusTruth() {
    ThicknessMap t = ThicknessMap::Empty(MapGrid{0.0, 1.0, 11, 36}, true);
    t.hole_mask.assign(t.grid.size(), 0);
    for (int i = 0; i < t.grid.n_x; ++i)
        for (int j = 0; j < t.grid.n_theta; ++j) {
            const std::size_t k = t.grid.Index(i, j);
            t.inner_radius[k] = static_cast<float>(50.0 + 0.1 * t.grid.X(i));
            t.outer_radius[k] = static_cast<float>(56.0 + std::cos(t.grid.Theta(j)));
            t.thickness[k] = t.outer_radius[k] - t.inner_radius[k];
        }
    t.hole_mask[t.grid.Index(5, 0)] = 1;
    return t;
}

Eigen::Vector3f At(double x, double theta, double r) {
    return Eigen::Vector3f(float(x), float(r * std::cos(theta)), float(r * std::sin(theta)));
}

TEST(ComparePointsToTruth, RadialResidualsAgainstTheNearerWall) {
    const ThicknessMap truth = RadiusTruth();
    PointCloud points;
    points.points = {At(2.0, 0.3, 50.2 + 0.02),   // inner wall, +0.02
                     At(7.5, 1.0, 50.75 - 0.04),  // inner wall between rows, -0.04
                     At(5.2, 0.05, 50.52),        // inner, on a hole pixel, 0
                     At(3.0, 2 * M_PI / 36 * 7, 56.0 + std::cos(2 * M_PI / 36 * 7) + 0.03),
                     At(10.5, 0.0, 50.0),   // beyond the last row
                     At(-1.0, 0.0, 50.0)};  // before the first
    const PointTruthStats s = ComparePointsToTruth(truth, points);
    EXPECT_EQ(s.points, 4u);
    EXPECT_EQ(s.inner, 3u);
    EXPECT_EQ(s.outside, 2u);
    EXPECT_EQ(s.in_holes, 1u);
    const double rms = std::sqrt((0.02 * 0.02 + 0.04 * 0.04 + 0.03 * 0.03) / 4.0);
    EXPECT_NEAR(s.rmse, rms, 1e-5);
    EXPECT_NEAR(s.bias, (0.02 - 0.04 + 0.03) / 4.0, 1e-5);
    EXPECT_NEAR(s.max_abs, 0.04, 1e-5);
    EXPECT_NEAR(s.p99_abs, 0.04, 1e-5);
    const std::string json = FormatPointTruthStatsJson(ComparePointsToTruth(truth, PointCloud{}));
    EXPECT_NE(json.find("\"rmse\":null"), std::string::npos) << json;
    EXPECT_THROW(ComparePointsToTruth(Map({1, 2}, 1, 2), points), InputError);
}

}  // namespace
}  // namespace pipewall
