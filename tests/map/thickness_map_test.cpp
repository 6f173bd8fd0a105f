#include "pipewall/map/thickness_map.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"

namespace pipewall {
namespace {

TEST(GridCovering, RowsAtSliceCentresOfExactMultiple) {
    const MapGrid g = GridCovering(10.0, 11.5, 0.5, 1.0);
    EXPECT_EQ(g.n_x, 3);
    EXPECT_DOUBLE_EQ(g.x_start, 10.25);
    EXPECT_DOUBLE_EQ(g.X(2), 11.25);
    EXPECT_EQ(g.n_theta, 360);
    EXPECT_DOUBLE_EQ(g.dx, 0.5);
}

TEST(GridCovering, LeftoverSplitEvenlyBetweenEnds) {
    // 1.7 mm at 0.5 mm: 3 slices, 0.2 mm left over, 0.1 mm at each end.
    const MapGrid g = GridCovering(0.0, 1.7, 0.5, 1.0);
    EXPECT_EQ(g.n_x, 3);
    EXPECT_NEAR(g.x_start, 0.35, 1e-12);
    EXPECT_NEAR(1.7 - g.X(g.n_x - 1), g.x_start - 0.0, 1e-12);
}

TEST(GridCovering, ThetaStepDividesTheFullTurn) {
    EXPECT_EQ(GridCovering(0, 1, 0.5, 0.25).n_theta, 1440);
    EXPECT_EQ(GridCovering(0, 1, 0.5, 0.7).n_theta, 514);  // 360 / 0.7 = 514.29
    EXPECT_EQ(GridCovering(0, 1, 0.5, 500.0).n_theta, 1);
    const MapGrid g = GridCovering(0, 1, 0.5, 0.7);
    EXPECT_NEAR(g.n_theta * g.dtheta(), 2 * M_PI, 1e-12);
}

TEST(GridCovering, RejectsBadSteps) {
    try {
        GridCovering(0, 10, -2, 1);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("map: dx must be > 0, got -2"), std::string::npos)
            << e.what();
    }
    EXPECT_THROW(GridCovering(0, 10, 0, 1), ConfigError);
    EXPECT_THROW(GridCovering(0, 10, 1, 0), ConfigError);
    EXPECT_THROW(GridCovering(0, 0.4, 0.5, 1), ConfigError);
    EXPECT_THROW(GridCovering(0, NAN, 0.5, 1), ConfigError);
    // Issue 13: 360 / 1e-7 = 3.6e9 columns overflowed the int cast and gave a 1-column grid.
    try {
        GridCovering(0, 10, 0.5, 1e-7);
        ADD_FAILURE() << "accepted";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "map: dtheta_deg gives more than 2^31 columns (360 / dtheta_deg), got 1e-07");
    }
}

TEST(ValidateGrid, NamesTheCaller) {
    MapGrid g;
    g.n_x = 0;
    g.n_theta = 4;
    try {
        ValidateGrid(g, "stage.x");
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("stage.x: grid n_x must be >= 1, got 0"),
                  std::string::npos)
            << e.what();
    }
}

TEST(ThicknessMap, EmptyAllocatesNaNLayers) {
    MapGrid g{0.0, 1.0, 3, 4};
    const ThicknessMap m = ThicknessMap::Empty(g, true);
    ASSERT_EQ(m.thickness.size(), 12u);
    ASSERT_EQ(m.inner_radius.size(), 12u);
    ASSERT_EQ(m.outer_radius.size(), 12u);
    ASSERT_EQ(m.filled.size(), 12u);
    EXPECT_TRUE(m.hole_mask.empty());
    for (std::size_t p = 0; p < 12; ++p) {
        EXPECT_TRUE(std::isnan(m.thickness[p]));
        EXPECT_TRUE(std::isnan(m.outer_radius[p]));
        EXPECT_EQ(m.filled[p], 0);
    }
    EXPECT_TRUE(ThicknessMap::Empty(g, false).inner_radius.empty());
}

// Builds a map from a picture: '#' = measured value (row index + 1), '.' = NaN.
ThicknessMap FromPicture(const std::vector<std::string>& rows) {
    MapGrid g{0.0, 1.0, static_cast<int>(rows.size()), static_cast<int>(rows[0].size())};
    ThicknessMap m = ThicknessMap::Empty(g, false);
    for (int i = 0; i < g.n_x; ++i) {
        for (int j = 0; j < g.n_theta; ++j) {
            if (rows[i][j] == '#') m.at(i, j) = static_cast<float>(i + 1);
        }
    }
    return m;
}

TEST(ComputeMapStats, CountsHolesWithThetaWrapButNotAcrossRows) {
    const ThicknessMap m = FromPicture({
        ".##.##.",  // row 0: the NaNs at columns 0 and 6 touch across θ = 0
        "####.##",  // column 4 joins the hole above it (8-connected)
        "######.",  // column 6 of row 2 touches column 0 of row 3 diagonally across the wrap
        ".######", "#######",
        "###.###",  // isolated
        "######.",  // last row's end must not wrap to row 0's start
    });
    const MapStats s = ComputeMapStats(m);
    EXPECT_EQ(s.pixels, 49u);
    EXPECT_EQ(s.finite, 49u - 8u);
    EXPECT_NEAR(s.coverage, 41.0 / 49.0, 1e-12);
    // Regions: {r0c0, r0c6}, {r0c3, r1c4}, {r2c6, r3c0}, {r5c3}, {r6c6}.
    EXPECT_EQ(s.hole_count, 5u);
    EXPECT_DOUBLE_EQ(s.min, 1.0);
    EXPECT_DOUBLE_EQ(s.max, 7.0);
}

TEST(ComputeMapStats, MeanOverFiniteOnly) {
    ThicknessMap m = FromPicture({"#.", "##"});
    const MapStats s = ComputeMapStats(m);
    EXPECT_DOUBLE_EQ(s.mean, (1.0 + 2.0 + 2.0) / 3.0);
    EXPECT_EQ(s.hole_count, 1u);
    m.thickness.assign(4, NAN);
    const MapStats empty = ComputeMapStats(m);
    EXPECT_EQ(empty.finite, 0u);
    EXPECT_TRUE(std::isnan(empty.mean));
    EXPECT_EQ(empty.hole_count, 1u);
}

TEST(ComputeMapStats, RejectsWrongLayerSize) {
    ThicknessMap m = FromPicture({"##", "##"});
    m.thickness.pop_back();
    EXPECT_THROW(ComputeMapStats(m), InputError);
}

}  // namespace
}  // namespace pipewall
