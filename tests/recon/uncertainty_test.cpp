#include "pipewall/recon/uncertainty.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr double kRin = 50.0, kRout = 56.0, kNoise = 0.05, kSupport = 2.0;

ThicknessMap WallMap() {
    ThicknessMap map;
    map.grid.x_start = 0.25;
    map.grid.dx = 0.5;
    map.grid.n_x = 80;
    map.grid.n_theta = 360;
    map.thickness.assign(map.grid.size(), float(kRout - kRin));
    map.inner_radius.assign(map.grid.size(), float(kRin));
    map.outer_radius.assign(map.grid.size(), float(kRout));
    return map;
}

// Uniformly random points on the cylinder of radius r, x in [-2, 42], `density` per mm², with
// Gaussian radial noise of kNoise; `density_at(x)` scales the density along x.
PointCloud NoisyCylinder(double r, double density, std::mt19937& rng,
                         double (*density_at)(double x) = nullptr) {
    const double x0 = -2.0, x1 = 42.0;
    const auto count = static_cast<std::size_t>(density * (x1 - x0) * 2.0 * M_PI * r);
    std::uniform_real_distribution<double> ux(x0, x1), ut(0.0, 2.0 * M_PI), keep(0.0, 1.0);
    std::normal_distribution<double> noise(0.0, kNoise);
    PointCloud cloud;
    for (std::size_t i = 0; i < count; ++i) {
        const double x = ux(rng), t = ut(rng);
        if (density_at && keep(rng) > density_at(x)) continue;
        const double rr = r + noise(rng);
        cloud.points.emplace_back(float(x), float(rr * std::cos(t)), float(rr * std::sin(t)));
    }
    return cloud;
}

UncertaintyParams Support() {
    UncertaintyParams params;
    params.inner_support_radius = params.outer_support_radius = kSupport;
    return params;
}

double MedianOf(std::vector<float> values) {
    values.erase(std::remove_if(values.begin(), values.end(), [](float v) { return !std::isfinite(v); }),
                 values.end());
    std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
    return values[values.size() / 2];
}

TEST(EstimateThicknessSigma, RecoversTheScanNoiseAndTheSupportsAveraging) {
    std::mt19937 rng(3);
    const double density = 4.0;
    const PointCloud inner = NoisyCylinder(kRin, density, rng);
    const PointCloud outer = NoisyCylinder(kRout, density, rng);
    ThicknessMap map = WallMap();
    const UncertaintyReport report = EstimateThicknessSigma(map, inner, outer, Support());
    EXPECT_NEAR(report.inner_noise, kNoise, 0.05 * kNoise);
    EXPECT_NEAR(report.outer_noise, kNoise, 0.05 * kNoise);
    EXPECT_EQ(report.pixels, map.grid.size());
    // On the exact surface each wall's σ² is the points' mean offset (σ²/N on average) plus the
    // σ²/N the estimator adds, N = (Σφ)²/Σφ² = λπρ²·9/25 for φ = (1 − d²/ρ²)⁴ at density λ; the
    // thickness adds two walls: σ ≈ 2σ_n/√N.
    const double n_eff = density * M_PI * kSupport * kSupport * 9.0 / 25.0;
    const double expected = 2.0 * kNoise / std::sqrt(n_eff);
    EXPECT_NEAR(MedianOf(map.sigma), expected, 0.12 * expected);
    EXPECT_NEAR(report.median_sigma, MedianOf(map.sigma), 1e-7);
}

TEST(EstimateThicknessSigma, SparserScanGivesWiderSigma) {
    std::mt19937 rng(5);
    // Density 4 per mm² for x < 20, a quarter of that beyond: σ doubles.
    const auto quarter_beyond_20 = [](double x) { return x < 20.0 ? 1.0 : 0.25; };
    const PointCloud inner = NoisyCylinder(kRin, 4.0, rng, quarter_beyond_20);
    const PointCloud outer = NoisyCylinder(kRout, 4.0, rng, quarter_beyond_20);
    ThicknessMap map = WallMap();
    EstimateThicknessSigma(map, inner, outer, Support());
    const std::vector<float> dense(map.sigma.begin() + map.grid.Index(4, 0),
                                   map.sigma.begin() + map.grid.Index(36, 0));
    const std::vector<float> sparse(map.sigma.begin() + map.grid.Index(44, 0),
                                    map.sigma.begin() + map.grid.Index(76, 0));
    EXPECT_NEAR(MedianOf(sparse) / MedianOf(dense), 2.0, 0.25);
}

TEST(EstimateThicknessSigma, SurfaceOffFromItsPointsWidensSigma) {
    std::mt19937 rng(9);
    const PointCloud inner = NoisyCylinder(kRin, 4.0, rng);
    const PointCloud outer = NoisyCylinder(kRout, 4.0, rng);
    ThicknessMap map = WallMap();
    // The outer surface 0.3 mm off its points over a 10 mm × 30° patch: a misfit.
    for (int i = 30; i < 50; ++i)
        for (int j = 100; j < 130; ++j) {
            map.outer_radius[map.grid.Index(i, j)] += 0.3f;
            map.thickness[map.grid.Index(i, j)] += 0.3f;
        }
    EstimateThicknessSigma(map, inner, outer, Support());
    // Inside the patch, farther than a support radius from its edge, σ covers the offset.
    for (int i = 36; i < 44; ++i)
        for (int j = 106; j < 124; ++j) EXPECT_GE(map.sigma[map.grid.Index(i, j)], 0.26f);
    EXPECT_LT(map.sigma[map.grid.Index(10, 10)], 0.05f);
}

TEST(EstimateThicknessSigma, OnlyMeasuredPixelsGetSigma) {
    std::mt19937 rng(11);
    const PointCloud inner = NoisyCylinder(kRin, 2.0, rng);
    const PointCloud outer = NoisyCylinder(kRout, 2.0, rng);
    ThicknessMap map = WallMap();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    map.filled.assign(map.grid.size(), 0);
    map.filled[map.grid.Index(5, 5)] = 1;
    map.thickness[map.grid.Index(6, 6)] = nan;
    map.inner_radius[map.grid.Index(6, 6)] = nan;
    const UncertaintyReport report = EstimateThicknessSigma(map, inner, outer, Support());
    EXPECT_TRUE(std::isnan(map.sigma[map.grid.Index(5, 5)]));
    EXPECT_TRUE(std::isnan(map.sigma[map.grid.Index(6, 6)]));
    EXPECT_TRUE(std::isfinite(map.sigma[map.grid.Index(7, 7)]));
    EXPECT_EQ(report.pixels, map.grid.size() - 2);
}

TEST(EstimateThicknessSigma, RejectsBadInput) {
    ThicknessMap map = WallMap();
    PointCloud points;
    points.points.emplace_back(1.0f, float(kRin), 0.0f);
    UncertaintyParams params = Support();
    params.outer_support_radius = 0.0;
    EXPECT_THROW(EstimateThicknessSigma(map, points, points, params), ConfigError);
    PointCloud bad = points;
    bad.points.emplace_back(std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f);
    EXPECT_THROW(EstimateThicknessSigma(map, bad, points, Support()), InputError);
    map.outer_radius.clear();
    EXPECT_THROW(EstimateThicknessSigma(map, points, points, Support()), InputError);
}

}  // namespace
}  // namespace pipewall
