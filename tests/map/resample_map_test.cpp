#include "pipewall/map/resample_map.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "pipewall/error.h"

namespace pipewall {
namespace {

// f(x, θ) = 3 + 0.5 x + 2 cos θ: linear in x (bilinear is exact), smooth and periodic in θ.
double Field(double x, double theta) { return 3.0 + 0.5 * x + 2.0 * std::cos(theta); }

TEST(ResampleMap, InterpolatesBilinearlyWithThetaWrapping) {
    ThicknessMap source = ThicknessMap::Empty(MapGrid{0.0, 1.0, 11, 72}, false);  // 5° columns
    for (int i = 0; i < source.grid.n_x; ++i) {
        for (int j = 0; j < source.grid.n_theta; ++j) {
            source.at(i, j) = static_cast<float>(Field(source.grid.X(i), source.grid.Theta(j)));
        }
    }
    const MapGrid target{-0.5, 0.37, 30, 100};  // rows from -0.5 to 10.23 mm, 3.6° columns
    const ThicknessMap out = ResampleMap(source, target);
    ASSERT_EQ(out.grid, target);
    const double dtheta = source.grid.dtheta();
    // Linear interpolation of 2 cos θ between nodes dθ apart is off by at most 2·dθ²/8.
    const double tolerance = 2.0 * dtheta * dtheta / 8.0 + 1e-5;
    int inside = 0;
    for (int i = 0; i < target.n_x; ++i) {
        const double x = target.X(i);
        for (int j = 0; j < target.n_theta; ++j) {
            const float v = out.at(i, j);
            if (x < 0.0 || x > 10.0) {
                EXPECT_TRUE(std::isnan(v)) << "x " << x;
                continue;
            }
            ++inside;
            ASSERT_TRUE(std::isfinite(v)) << x << " " << j;
            EXPECT_NEAR(v, Field(x, target.Theta(j)), tolerance) << x << " " << j;
        }
    }
    EXPECT_EQ(inside, 27 * 100);  // rows 2 (x = 0.24) to 28 (x = 9.86)
    // A target column between the last source column (355°) and 360° uses column 0 as well.
    const MapGrid wrap{5.0, 1.0, 1, 144};  // 2.5° columns: column 143 is at 357.5°
    const ThicknessMap w = ResampleMap(source, wrap);
    const double expected = 0.5 * (source.at(5, 71) + source.at(5, 0));
    EXPECT_NEAR(w.at(0, 143), expected, 1e-5);
}

TEST(ResampleMap, NoDataAndHolesSpreadOnlyToTheirNeighbours) {
    ThicknessMap source = ThicknessMap::Empty(MapGrid{0.0, 1.0, 5, 8}, false);
    std::fill(source.thickness.begin(), source.thickness.end(), 4.0f);
    source.hole_mask.assign(source.grid.size(), 0);
    source.at(2, 3) = NAN;
    source.hole_mask[source.grid.Index(1, 6)] = 1;
    // Target pixels halfway between source rows and columns see four source pixels each.
    const MapGrid target{0.5, 1.0, 4, 16};
    const ThicknessMap out = ResampleMap(source, target);
    ASSERT_EQ(out.hole_mask.size(), target.size());
    for (int i = 0; i < target.n_x; ++i) {
        for (int j = 0; j < target.n_theta; ++j) {
            // Odd target columns lie between source columns (j − 1) / 2 and (j + 1) / 2.
            const int c0 = j / 2;
            const int c1 = (j % 2 == 0) ? c0 : (c0 + 1) % 8;
            const auto touches = [&](int r, int c) {
                return (i == r || i + 1 == r) && (c0 == c || c1 == c);
            };
            EXPECT_EQ(std::isnan(out.at(i, j)), touches(2, 3)) << i << " " << j;
            EXPECT_EQ(out.hole_mask[target.Index(i, j)] == 1, touches(1, 6)) << i << " " << j;
            if (!touches(2, 3)) {
                EXPECT_FLOAT_EQ(out.at(i, j), 4.0f);
            }
        }
    }
    EXPECT_THROW(ResampleMap(ThicknessMap{}, target), ConfigError);
}

}  // namespace
}  // namespace pipewall
