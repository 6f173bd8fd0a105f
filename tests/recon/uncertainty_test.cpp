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

ThicknessMap WallMap(int n_x = 80, int n_theta = 360, double r_in = kRin, double r_out = kRout) {
    ThicknessMap map;
    map.grid.x_start = 0.25;
    map.grid.dx = 0.5;
    map.grid.n_x = n_x;
    map.grid.n_theta = n_theta;
    map.thickness.assign(map.grid.size(), float(r_out - r_in));
    map.inner_radius.assign(map.grid.size(), float(r_in));
    map.outer_radius.assign(map.grid.size(), float(r_out));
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

// σ by the definition, every point against every measured pixel with no search structure: the
// weights, effective counts, offsets, scatters, wall noise and their sum.
std::vector<float> BruteForceSigma(const ThicknessMap& map, const PointCloud& inner,
                                   const PointCloud& outer, double support) {
    const MapGrid& g = map.grid;
    struct Stats {  // as the estimator keeps them, in float
        float count = 0.0f, offset = 0.0f, scatter = std::numeric_limits<float>::quiet_NaN();
    };
    const auto wall_stats = [&](const PointCloud& cloud, const std::vector<float>& radius) {
        std::vector<Eigen::Vector4d> points;  // x, y, z, offset
        for (const Eigen::Vector3f& p : cloud.points) {
            const double theta = std::atan2(double{p.z()}, double{p.y()});
            BilinearTaps taps;
            if (!BilinearTapsAt(g, p.x(), theta, taps)) continue;
            double surface = 0.0;
            for (int t = 0; t < 4; ++t) surface += taps.weight[t] * radius[taps.index[t]];
            const double offset = std::hypot(double{p.y()}, double{p.z()}) - surface;
            points.emplace_back(p.x(), p.y(), p.z(), float(offset));
        }
        std::vector<Stats> stats(g.size());
        for (int i = 0; i < g.n_x; ++i)
            for (int j = 0; j < g.n_theta; ++j) {
                const std::size_t k = g.Index(i, j);
                const double r = radius[k];
                const Eigen::Vector3d hit(g.X(i), r * std::cos(g.Theta(j)),
                                          r * std::sin(g.Theta(j)));
                double sw = 0.0, sw2 = 0.0, swe = 0.0, swe2 = 0.0;
                for (const Eigen::Vector4d& p : points) {
                    const double d2 = (p.head<3>() - hit).squaredNorm();
                    if (d2 >= support * support) continue;
                    const double w = std::pow(1.0 - d2 / (support * support), 4);
                    sw += w;
                    sw2 += w * w;
                    swe += w * p.w();
                    swe2 += w * p.w() * p.w();
                }
                if (sw == 0.0) continue;
                Stats& s = stats[k];
                s.count = float(sw * sw / sw2);
                s.offset = float(swe / sw);
                const double var = std::max(0.0, swe2 / sw - (swe / sw) * (swe / sw));
                if (s.count >= 3.0f) s.scatter = float(std::sqrt(var * s.count / (s.count - 1.0)));
            }
        return stats;
    };
    const auto noise = [](const std::vector<Stats>& stats) {
        std::vector<float> scatters;
        for (const Stats& s : stats) scatters.push_back(s.scatter);
        return MedianOf(scatters);
    };
    const auto variance = [](const Stats& s, double wall_noise) {
        const double scatter =
            std::isfinite(s.scatter) ? std::max(double{s.scatter}, wall_noise) : wall_noise;
        return scatter * scatter / std::max(1.0, double{s.count}) + double{s.offset} * s.offset;
    };
    const std::vector<Stats> in = wall_stats(inner, map.inner_radius);
    const std::vector<Stats> out = wall_stats(outer, map.outer_radius);
    const double in_noise = noise(in), out_noise = noise(out);
    std::vector<float> sigma(g.size());
    for (std::size_t k = 0; k < g.size(); ++k)
        sigma[k] = float(std::sqrt(variance(in[k], in_noise) + variance(out[k], out_noise)));
    return sigma;
}

// The search for each hit's points in its support (by rows, and by the angular reach at each
// point's radius) finds exactly the points within it: σ equals the brute-force sum, across the
// θ = ±π seam, on an oval wall (hits at several radii in one row) and on a pipe narrower than
// its support (hits reached from all around).
TEST(EstimateThicknessSigma, EqualsTheSumOverAllPoints) {
    for (const double r_in : {50.0, 1.5}) {
        SCOPED_TRACE(r_in);
        const double r_out = r_in + 1.0, oval = r_in > 10.0 ? 0.4 : 0.0;
        std::mt19937 rng(13);
        std::uniform_real_distribution<double> ux(-2.0, 12.0), ut(-M_PI, M_PI);
        std::normal_distribution<double> noise(0.0, kNoise);
        ThicknessMap map = WallMap(20, 180, r_in, r_out);
        for (int i = 0; i < map.grid.n_x; ++i)
            for (int j = 0; j < map.grid.n_theta; ++j) {
                const double bulge = oval * std::cos(2.0 * map.grid.Theta(j));
                map.inner_radius[map.grid.Index(i, j)] += float(bulge);
                map.outer_radius[map.grid.Index(i, j)] += float(bulge);
            }
        const auto wall = [&](double r) {
            PointCloud cloud;
            const auto count = static_cast<std::size_t>(1.5 * 14.0 * 2.0 * M_PI * r) + 200;
            for (std::size_t q = 0; q < count; ++q) {
                const double x = ux(rng), t = ut(rng);
                const double rr = r + oval * std::cos(2.0 * t) + noise(rng);
                cloud.points.emplace_back(float(x), float(rr * std::cos(t)),
                                          float(rr * std::sin(t)));
            }
            return cloud;
        };
        const PointCloud inner = wall(r_in), outer = wall(r_out);
        const std::vector<float> expected = BruteForceSigma(map, inner, outer, kSupport);
        EstimateThicknessSigma(map, inner, outer, Support());
        std::size_t off = 0;
        double worst = 0.0;
        for (std::size_t k = 0; k < expected.size(); ++k) {
            const double relative = std::abs(double{map.sigma[k]} - expected[k]) / expected[k];
            if (!(relative < 1e-6)) ++off;  // NaN included
            if (relative > worst) worst = relative;
        }
        EXPECT_EQ(off, 0u) << "worst relative difference " << worst;
    }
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
