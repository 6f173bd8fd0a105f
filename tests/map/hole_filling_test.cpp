#include "pipewall/map/hole_filling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <set>
#include <utility>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

using Pixel = std::pair<int, int>;

ThicknessMap Sample(const MapGrid& grid, const std::function<double(double, double)>& truth) {
    ThicknessMap m = ThicknessMap::Empty(grid, false);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            m.at(i, j) = static_cast<float>(truth(grid.X(i), grid.Theta(j)));
        }
    }
    return m;
}

std::vector<Pixel> Block(int i0, int i1, std::vector<int> columns) {
    std::vector<Pixel> pixels;
    for (int i = i0; i <= i1; ++i) {
        for (const int j : columns) pixels.push_back({i, j});
    }
    return pixels;
}

void Punch(ThicknessMap& m, const std::vector<Pixel>& pixels) {
    for (const auto& [i, j] : pixels) m.at(i, j) = NAN;
}

// Smooth wall t(x, θ) = 12 + sin θ + 0.01 x on a 60 x 360 grid (0.5 mm, 1°) of radius 100 mm:
// one column is 1.745 mm of arc, so holes up to 5 columns and 19 rows are "small" (< 10 mm).
class SmoothFieldHoles : public ::testing::Test {
   protected:
    void SetUp() override {
        grid_ = MapGrid{0.25, 0.5, 60, 360};
        truth_ = [](double x, double theta) { return 12.0 + std::sin(theta) + 0.01 * x; };
        map_ = Sample(grid_, truth_);
        small_ = {Block(20, 22, {100, 101, 102}),   // interior 3 x 3
                  Block(30, 31, {358, 359, 0, 1}),  // straddles θ = 0
                  Block(0, 1, {200, 201, 202}),     // touches the first row
                  Block(50, 50, {50})};             // single pixel
        large_ = {Block(40, 44, {250, 251, 252, 253, 254, 255, 256, 257, 258, 259}),  // 17.5 mm
                  Block(5, 30, {300})};                                               // 13 mm
        for (const auto& h : small_) Punch(map_, h);
        for (const auto& h : large_) Punch(map_, h);
    }
    MapGrid grid_;
    std::function<double(double, double)> truth_;
    ThicknessMap map_;
    std::vector<std::vector<Pixel>> small_;
    std::vector<std::vector<Pixel>> large_;
};

TEST_F(SmoothFieldHoles, FillsSmallHolesCloseToTruthAndLeavesLargeOnes) {
    HoleFillParams params;
    params.reference_radius = 100.0;
    const HoleFillReport report = FillHoles(map_, params);
    EXPECT_EQ(report.holes_total, 6u);
    EXPECT_EQ(report.holes_filled, 4u);
    EXPECT_EQ(report.pixels_filled, 9u + 8u + 6u + 1u);
    EXPECT_EQ(report.iterations, 2);  // the 3 x 3 hole needs two sweeps (ring, then centre)

    std::set<Pixel> expected_filled;
    double max_error = 0.0;
    for (const auto& hole : small_) {
        // Every filled value is a positive-weight mean of known values or of values filled
        // earlier, hence a convex combination of the measured pixels bordering the hole: it lies
        // within the truth's range over the hole's 1-pixel dilation.
        double lo = INFINITY;
        double hi = -INFINITY;
        for (const auto& [i, j] : hole) {
            for (int di = -1; di <= 1; ++di) {
                for (int dj = -1; dj <= 1; ++dj) {
                    const int ni = i + di;
                    if (ni < 0 || ni >= grid_.n_x) continue;
                    const double t = truth_(grid_.X(ni), grid_.Theta((j + dj + 360) % 360));
                    lo = std::min(lo, t);
                    hi = std::max(hi, t);
                }
            }
        }
        for (const auto& [i, j] : hole) {
            expected_filled.insert({i, j});
            const double v = map_.at(i, j);
            EXPECT_GE(v, lo - 1e-5);
            EXPECT_LE(v, hi + 1e-5);
            max_error = std::max(max_error, std::abs(v - truth_(grid_.X(i), grid_.Theta(j))));
        }
    }
    // The field changes by at most ~0.07 mm across a hole's dilation (|d sin θ| <= 4° = 0.07 rad).
    EXPECT_LT(max_error, 0.03);
    RecordProperty("max_fill_error_mm", std::to_string(max_error));

    for (const auto& hole : large_) {
        for (const auto& [i, j] : hole) EXPECT_TRUE(std::isnan(map_.at(i, j))) << i << "," << j;
    }
    for (int i = 0; i < grid_.n_x; ++i) {
        for (int j = 0; j < grid_.n_theta; ++j) {
            EXPECT_EQ(map_.filled[grid_.Index(i, j)], expected_filled.count({i, j}) ? 1 : 0)
                << i << "," << j;
        }
    }
}

TEST(FillHoles, ReproducesFieldLinearInXForOneRowHoles) {
    // With the symmetric kernel, rows i-1 and i+1 contribute equal weight, so a hole one row tall
    // (any length, here across θ = 0) in t = 5 + 0.3 x is filled exactly; so is a lone pixel.
    const MapGrid grid{0.0, 1.0, 20, 36};
    const auto truth = [](double x, double) { return 5.0 + 0.3 * x; };
    ThicknessMap m = Sample(grid, truth);
    Punch(m, Block(10, 10, {33, 34, 35, 0, 1, 2}));
    Punch(m, Block(4, 4, {7}));
    HoleFillParams params;
    params.reference_radius = 10.0;  // 10° columns of 1.75 mm: the 6-column hole is 10.5 mm wide
    params.max_diameter = 12.0;
    const HoleFillReport report = FillHoles(m, params);
    EXPECT_EQ(report.holes_filled, 2u);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            EXPECT_NEAR(m.at(i, j), truth(grid.X(i), 0), 2e-6) << i << "," << j;
        }
    }
}

TEST(FillHoles, KernelWeightsEdgesTwiceCorners) {
    // Rows: 3, columns: 5, the centre (1, 2) missing; hand-computed weighted mean:
    // corners 1, 3, 7, 9 (weight 1) and edges 2, 4, 6, 8 (weight 2):
    // (1 + 3 + 7 + 9 + 2 * (2 + 4 + 6 + 8)) / 12 = 60 / 12 = 5.
    const MapGrid grid{0.0, 1.0, 3, 5};
    ThicknessMap m = ThicknessMap::Empty(grid, false);
    const float values[3][5] = {{50, 1, 2, 3, 50}, {50, 4, NAN, 6, 50}, {50, 7, 8, 9, 50}};
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 5; ++j) m.at(i, j) = values[i][j];
    }
    HoleFillParams params;
    params.reference_radius = 1.0;
    FillHoles(m, params);
    EXPECT_FLOAT_EQ(m.at(1, 2), 5.0f);
    EXPECT_EQ(m.filled[grid.Index(1, 2)], 1);

    // The same kernel at the first row (no row above) and across the wrap at column 0:
    // neighbours of (0, 0): (0, 4) = 50 and (0, 1) = 1 (weight 2), (1, 4) = 50 and (1, 1) = 4
    // (weight 1), (1, 0) = 50 (weight 2): (2*50 + 2*1 + 50 + 4 + 2*50) / 8 = 256 / 8 = 32.
    ThicknessMap edge = ThicknessMap::Empty(grid, false);
    for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 5; ++j) edge.at(i, j) = values[i][j];
    }
    edge.at(1, 2) = 5.0f;
    edge.at(0, 0) = NAN;
    FillHoles(edge, params);
    EXPECT_FLOAT_EQ(edge.at(0, 0), 32.0f);
}

TEST(FillHoles, FillsRadiusLayersAndTakesReferenceRadiusFromOuterLayer) {
    // Outer radius 100 mm at 1°: 5 columns = 8.7 mm (filled), 6 columns = 10.5 mm (not filled).
    const MapGrid grid{0.0, 0.5, 10, 360};
    ThicknessMap m = ThicknessMap::Empty(grid, true);
    for (std::size_t p = 0; p < grid.size(); ++p) {
        const int i = static_cast<int>(p / grid.n_theta);
        m.inner_radius[p] = 90.0f + 0.1f * i;
        m.outer_radius[p] = 100.0f;
        m.thickness[p] = m.outer_radius[p] - m.inner_radius[p];
    }
    for (const auto& [i, j] : Block(3, 3, {10, 11, 12, 13, 14})) {
        m.at(i, j) = NAN;
        m.inner_radius[grid.Index(i, j)] = NAN;
        m.outer_radius[grid.Index(i, j)] = NAN;
    }
    Punch(m, Block(6, 6, {100, 101, 102, 103, 104, 105}));
    const HoleFillReport report = FillHoles(m);
    EXPECT_EQ(report.holes_filled, 1u);
    EXPECT_TRUE(std::isnan(m.at(6, 102)));
    for (int j = 10; j <= 14; ++j) {
        const std::size_t p = grid.Index(3, j);
        EXPECT_NEAR(m.outer_radius[p], 100.0f, 1e-4);
        EXPECT_NEAR(m.inner_radius[p], 90.0f + 0.1f * 3, 1e-4);  // linear in x, one row tall
        EXPECT_NEAR(m.thickness[p], m.outer_radius[p] - m.inner_radius[p], 1e-4);
    }
}

TEST(FillHoles, FilledHoleSigmaIsTheRingsSigmaAndItsSpread) {
    const MapGrid grid{0.0, 0.5, 10, 360};
    ThicknessMap m = ThicknessMap::Empty(grid, true);
    m.sigma.assign(grid.size(), 0.0f);
    for (std::size_t p = 0; p < grid.size(); ++p) {
        const int j = static_cast<int>(p % grid.n_theta);
        m.outer_radius[p] = 100.0f;
        m.thickness[p] = j % 2 ? 10.2f : 10.0f;
        m.sigma[p] = j % 2 ? 0.03f : 0.01f;
    }
    // A 2 × 2 hole; its ring is 12 pixels: columns 19 and 22 (4 rows each), 20 and 21 (2 rows).
    Punch(m, Block(4, 5, {20, 21}));
    for (const auto& [i, j] : Block(4, 5, {20, 21})) m.sigma[grid.Index(i, j)] = NAN;
    FillHoles(m);
    std::vector<double> ring_t, ring_s2;
    for (int i = 3; i <= 6; ++i)
        for (int j = 19; j <= 22; ++j) {
            if (i >= 4 && i <= 5 && j >= 20 && j <= 21) continue;
            ring_t.push_back(j % 2 ? 10.2 : 10.0);
            ring_s2.push_back(j % 2 ? 0.03 * 0.03 : 0.01 * 0.01);
        }
    ASSERT_EQ(ring_t.size(), 12u);
    double mean = 0.0, s2 = 0.0, var = 0.0;
    for (std::size_t k = 0; k < ring_t.size(); ++k) {
        mean += ring_t[k] / 12.0;
        s2 += ring_s2[k] / 12.0;
    }
    for (const double t : ring_t) var += (t - mean) * (t - mean) / 11.0;
    for (const auto& [i, j] : Block(4, 5, {20, 21})) {
        EXPECT_TRUE(m.filled[grid.Index(i, j)]);
        EXPECT_NEAR(m.sigma[grid.Index(i, j)], std::sqrt(s2 + var), 1e-6);
    }
    EXPECT_FLOAT_EQ(m.sigma[grid.Index(0, 0)], 0.01f);
}

TEST(FillHoles, NeedsAReferenceRadius) {
    ThicknessMap m = Sample(MapGrid{0.0, 1.0, 4, 8}, [](double, double) { return 1.0; });
    try {
        FillHoles(m);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("hole_filling.reference_radius"), std::string::npos)
            << e.what();
    }
}

TEST(FillHoles, ValidatesParams) {
    ThicknessMap m = Sample(MapGrid{0.0, 1.0, 4, 8}, [](double, double) { return 1.0; });
    HoleFillParams params;
    params.reference_radius = 50.0;
    params.max_diameter = -1.0;
    try {
        FillHoles(m, params);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("hole_filling.max_diameter: must be > 0, got -1"),
                  std::string::npos)
            << e.what();
    }
    params.max_diameter = 10.0;
    params.max_iterations = 0;
    EXPECT_THROW(FillHoles(m, params), ConfigError);
}

TEST(FillHoles, LeavesAnAllEmptyMapAlone) {
    ThicknessMap m = ThicknessMap::Empty(MapGrid{0.0, 1.0, 2, 2}, false);
    HoleFillParams params;
    params.reference_radius = 1.0;
    const HoleFillReport report = FillHoles(m, params);
    EXPECT_EQ(report.holes_total, 1u);
    EXPECT_EQ(report.holes_filled, 0u);
    EXPECT_EQ(report.pixels_filled, 0u);
    EXPECT_TRUE(std::isnan(m.at(0, 0)));
}

}  // namespace
}  // namespace pipewall
