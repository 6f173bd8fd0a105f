#include "pipewall/map/coverage.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr double kRin = 50.0, kRout = 56.0;

// A measured map: thickness 6 mm everywhere, rows x = 0.25 .. 19.75, 5° columns.
ThicknessMap MeasuredMap() {
    ThicknessMap map;
    map.grid.x_start = 0.25;
    map.grid.dx = 0.5;
    map.grid.n_x = 40;
    map.grid.n_theta = 72;
    map.thickness.assign(map.grid.size(), float(kRout - kRin));
    map.inner_radius.assign(map.grid.size(), float(kRin));
    map.outer_radius.assign(map.grid.size(), float(kRout));
    return map;
}

// Jittered samples of the cylinder of radius r over x in [x0, x1], spacing ≈ 1 mm, minus the
// points for which `hole` is true.
PointCloud Cylinder(double r, double x0, double x1, std::mt19937& rng,
                    const std::function<bool(double x, double theta)>& hole) {
    std::uniform_real_distribution<double> jitter(-0.2, 0.2);
    PointCloud cloud;
    const int n_theta = static_cast<int>(std::round(2.0 * M_PI * r));
    for (double x = x0; x <= x1 + 1e-9; x += 1.0)
        for (int j = 0; j < n_theta; ++j) {
            const double t = 2.0 * M_PI * (j + jitter(rng)) / n_theta;
            const double xx = x + jitter(rng);
            if (hole(xx, t)) continue;
            cloud.points.emplace_back(float(xx), float(r * std::cos(t)), float(r * std::sin(t)));
        }
    return cloud;
}

bool BruteCovered(const PointCloud& cloud, const Eigen::Vector3d& p, double d) {
    for (const auto& q : cloud.points)
        if ((q.cast<double>() - p).norm() <= d) return true;
    return false;
}

TEST(MaskUncoveredPixels, MatchesBruteForceAroundHolesAndShortWalls) {
    std::mt19937 rng(7);
    const double deg = M_PI / 180.0;
    // Inner wall: a hole at x in [5, 10], θ in [90°, 120°]. Outer wall scanned only up to x = 15.
    const PointCloud inner = Cylinder(kRin, 0.0, 20.0, rng, [&](double x, double t) {
        return x > 5.0 && x < 10.0 && t > 90 * deg && t < 120 * deg;
    });
    const PointCloud outer = Cylinder(kRout, 0.0, 15.0, rng, [](double, double) { return false; });
    ThicknessMap map = MeasuredMap();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    map.thickness[map.grid.Index(2, 3)] = nan;  // already no data: not checked
    map.inner_radius[map.grid.Index(3, 3)] = nan;  // cannot be verified: masked
    ThicknessMap expected = map;
    CoverageParams params;
    params.point_spacing = 1.0;
    params.local_neighbors = 0;  // one radius for all points: the brute force below uses it
    params.min_masked_area = 0.0;  // and every uncovered pixel is masked
    params.rim_share = 1.0;        // and every point's whole disc counts
    const auto report = MaskUncoveredPixels(map, inner, outer, params);
    EXPECT_DOUBLE_EQ(report.max_distance, 2.0);
    EXPECT_EQ(report.checked, map.grid.size() - 1);

    std::size_t masked = 0, inner_bad = 0, outer_bad = 0;
    for (int i = 0; i < map.grid.n_x; ++i)
        for (int j = 0; j < map.grid.n_theta; ++j) {
            const std::size_t k = map.grid.Index(i, j);
            if (std::isnan(expected.thickness[k])) {
                EXPECT_TRUE(std::isnan(map.thickness[k]));
                continue;
            }
            const double t = map.grid.Theta(j), x = map.grid.X(i);
            const Eigen::Vector3d dir(0.0, std::cos(t), std::sin(t));
            const Eigen::Vector3d axis(x, 0.0, 0.0);
            const bool in_ok = std::isfinite(expected.inner_radius[k]) &&
                               BruteCovered(inner, axis + kRin * dir, 2.0);
            const bool out_ok = BruteCovered(outer, axis + kRout * dir, 2.0);
            const bool keep = in_ok && out_ok;
            EXPECT_EQ(std::isfinite(map.thickness[k]), keep) << "row " << i << " col " << j;
            EXPECT_EQ(std::isfinite(map.inner_radius[k]), keep);
            EXPECT_EQ(std::isfinite(map.outer_radius[k]), keep);
            masked += !keep;
            inner_bad += !in_ok;
            outer_bad += !out_ok;
        }
    EXPECT_EQ(report.masked, masked);
    EXPECT_EQ(report.inner_uncovered, inner_bad);
    EXPECT_EQ(report.outer_uncovered, outer_bad);
    // Where the truth is obvious: the hole's middle and the unscanned outer end are masked, the
    // rest of the wall is kept.
    EXPECT_TRUE(std::isnan(map.at(15, 21)));  // x = 7.75, θ = 105°
    EXPECT_TRUE(std::isnan(map.at(39, 0)));   // x = 19.75 > 15 + 2
    EXPECT_FALSE(std::isnan(map.at(6, 0)));   // x = 3.25
    EXPECT_FALSE(std::isnan(map.at(24, 40)));
    EXPECT_GT(masked, 5u * 72);
    EXPECT_LT(masked, 12u * 72);
}

// Jittered lattice on the cylinder of radius r over x in [x0, x1] with the given spacing.
PointCloud Lattice(double r, double x0, double x1, double spacing, std::mt19937& rng,
                   const std::function<bool(double x, double theta)>& hole) {
    std::uniform_real_distribution<double> jitter(-0.2 * spacing, 0.2 * spacing);
    PointCloud cloud;
    const int n_theta = static_cast<int>(std::round(2.0 * M_PI * r / spacing));
    for (double x = x0; x <= x1; x += spacing)
        for (int j = 0; j < n_theta; ++j) {
            const double t = 2.0 * M_PI * j / n_theta + jitter(rng) / r;
            const double xx = x + jitter(rng);
            if (hole(xx, t)) continue;
            cloud.points.emplace_back(float(xx), float(r * std::cos(t)), float(r * std::sin(t)));
        }
    return cloud;
}

TEST(MaskUncoveredPixels, LocalSpacingKeepsSparseWallAndStillMasksHoles) {
    std::mt19937 rng(11);
    const double deg = M_PI / 180.0;
    // Dense (1 mm) for x < 10 with a hole of radius 3 mm at x = 5, θ = 180°; sparse (2.5 mm)
    // beyond: a scanner that sped up.
    const auto hole = [&](double x, double t) {
        return std::hypot(x - 5.0, kRin * (t - 180 * deg)) < 3.0;
    };
    PointCloud inner = Lattice(kRin, 0.0, 10.0, 1.0, rng, hole);
    const PointCloud sparse = Lattice(kRin, 10.5, 20.5, 2.5, rng, [](double, double) { return false; });
    inner.points.insert(inner.points.end(), sparse.points.begin(), sparse.points.end());
    PointCloud outer = Lattice(kRout, 0.0, 20.5, 1.0, rng, [](double, double) { return false; });

    CoverageParams params;
    params.point_spacing = 1.0;
    params.spacing_multiple = 1.5;

    ThicknessMap uniform_map = MeasuredMap();
    CoverageParams uniform = params;
    uniform.local_neighbors = 0;
    MaskUncoveredPixels(uniform_map, inner, outer, uniform);
    ThicknessMap local_map = MeasuredMap();
    MaskUncoveredPixels(local_map, inner, outer, params);

    std::size_t sparse_masked_uniform = 0, sparse_masked_local = 0;
    for (int i = 0; i < local_map.grid.n_x; ++i) {
        if (local_map.grid.X(i) < 11.0) continue;
        for (int j = 0; j < local_map.grid.n_theta; ++j) {
            sparse_masked_uniform += std::isnan(uniform_map.at(i, j));
            sparse_masked_local += std::isnan(local_map.at(i, j));
        }
    }
    EXPECT_GT(sparse_masked_uniform, 100u) << "the sparse wall should defeat one fixed radius";
    EXPECT_EQ(sparse_masked_local, 0u);
    // The hole's middle (x = 4.75, θ = 180°) stays no data with local scaling too.
    EXPECT_TRUE(std::isnan(local_map.at(9, 36)));
    EXPECT_FALSE(std::isnan(local_map.at(9, 0)));
}

TEST(MaskUncoveredPixels, RimRuleMasksDeepInsideAHoleButNotTheRimOrThePipeEnds) {
    std::mt19937 rng(13);
    const double deg = M_PI / 180.0;
    // The inner wall, scanned over x in [1.5, 18.5] at 0.85 mm, is missing for x in (8.7, 14)
    // over half the circumference: its rim is the row of points at x = 8.3 (± 0.17).
    const auto hole = [&](double x, double t) { return x > 8.7 && x < 14.0 && t < 180 * deg; };
    const PointCloud inner = Lattice(kRin, 1.5, 18.5, 0.85, rng, hole);
    const PointCloud outer = Lattice(kRout, 0.0, 20.0, 1.0, rng, [](double, double) { return false; });
    CoverageParams params;
    params.point_spacing = 1.0;
    params.local_neighbors = 0;  // every point covers 2 mm
    params.min_masked_area = 0.0;
    ThicknessMap whole_discs = MeasuredMap();
    CoverageParams no_rim_rule = params;
    no_rim_rule.rim_share = 1.0;
    MaskUncoveredPixels(whole_discs, inner, outer, no_rim_rule);
    ThicknessMap map = MeasuredMap();
    MaskUncoveredPixels(map, inner, outer, params);
    const int column = 18;  // θ = 90°, in the hole's middle
    const auto row = [&](double x) { return int(std::lround((x - map.grid.x_start) / map.grid.dx)); };
    // 1.45 mm past the rim row: within a rim point's 2 mm disc, but past the 1.2 mm that counts
    // with all of its covering points on one side.
    EXPECT_FALSE(std::isnan(whole_discs.at(row(9.75), column)));
    EXPECT_TRUE(std::isnan(map.at(row(9.75), column)));
    // 0.45 mm past it, the pixel is kept; so are the wall itself and the first and last rows,
    // 1.25 mm beyond the scan's ends, whose covering points lie on one side along the axis only
    // because the scan ends there.
    EXPECT_FALSE(std::isnan(map.at(row(8.75), column)));
    EXPECT_FALSE(std::isnan(map.at(row(7.25), column)));
    for (int j = 0; j < map.grid.n_theta; ++j) {
        EXPECT_FALSE(std::isnan(map.at(0, j))) << "first row, column " << j;
        EXPECT_FALSE(std::isnan(map.at(map.grid.n_x - 1, j))) << "last row, column " << j;
    }
}

TEST(MaskUncoveredPixels, KeepsLoneGapsButMasksHoles) {
    std::mt19937 rng(5);
    const double deg = M_PI / 180.0;
    // A 5 mm hole in the inner wall; elsewhere one uncovered pixel made by hand below.
    const PointCloud inner = Cylinder(kRin, 0.0, 20.0, rng, [&](double x, double t) {
        return std::hypot(x - 10.0, kRin * (t - 180 * deg)) < 5.0;
    });
    const PointCloud outer = Cylinder(kRout, 0.0, 20.0, rng, [](double, double) { return false; });
    ThicknessMap map = MeasuredMap();
    map.outer_radius[map.grid.Index(30, 10)] = 80.0f;  // a lone pixel no point covers
    CoverageParams params;
    params.point_spacing = 1.0;
    params.min_masked_area = 10.0;  // mm²; one pixel is 0.5 mm × 4.9 mm
    const auto report = MaskUncoveredPixels(map, inner, outer, params);
    EXPECT_FALSE(std::isnan(map.at(30, 10))) << "a lone gap keeps its value";
    EXPECT_TRUE(std::isnan(map.at(19, 36))) << "the hole's middle (x 9.75, 180°) is masked";
    EXPECT_GE(report.kept_small_gaps, 1u);
    EXPECT_GT(report.masked, 0u);
}

TEST(MaskUncoveredPixels, LeavesHoleFilledPixelsAndHonoursExplicitRadius) {
    std::mt19937 rng(3);
    const PointCloud inner = Cylinder(kRin, 0.0, 20.0, rng, [](double, double) { return false; });
    const PointCloud outer = Cylinder(kRout, 0.0, 20.0, rng, [](double, double) { return false; });
    ThicknessMap map = MeasuredMap();
    map.filled.assign(map.grid.size(), 0);
    map.filled[map.grid.Index(5, 5)] = 1;
    map.outer_radius[map.grid.Index(5, 5)] = 80.0f;  // far from every point, but hole-filled
    map.outer_radius[map.grid.Index(6, 6)] = 80.0f;  // far from every point: masked
    CoverageParams params;
    params.max_distance = 1.5;
    params.point_spacing = 100.0;  // ignored: max_distance wins
    params.min_masked_area = 0.0;
    const auto report = MaskUncoveredPixels(map, inner, outer, params);
    EXPECT_DOUBLE_EQ(report.max_distance, 1.5);
    EXPECT_EQ(report.checked, map.grid.size() - 1);
    EXPECT_EQ(report.masked, 1u);
    EXPECT_EQ(report.outer_uncovered, 1u);
    EXPECT_EQ(report.inner_uncovered, 0u);
    EXPECT_FALSE(std::isnan(map.at(5, 5)));
    EXPECT_TRUE(std::isnan(map.at(6, 6)));
}

TEST(MaskUncoveredPixels, EmptyWallMasksEverything) {
    std::mt19937 rng(5);
    const PointCloud inner = Cylinder(kRin, 0.0, 20.0, rng, [](double, double) { return false; });
    ThicknessMap map = MeasuredMap();
    CoverageParams params;
    params.point_spacing = 1.0;
    const auto report = MaskUncoveredPixels(map, inner, PointCloud{}, params);
    EXPECT_EQ(report.masked, map.grid.size());
    EXPECT_EQ(report.outer_uncovered, map.grid.size());
}

TEST(MaskUncoveredPixels, RejectsBadInput) {
    ThicknessMap map = MeasuredMap();
    PointCloud cloud;
    cloud.points.emplace_back(0.f, 50.f, 0.f);
    try {
        MaskUncoveredPixels(map, cloud, cloud, CoverageParams{});
        ADD_FAILURE();
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("recon.coverage"), std::string::npos);
        EXPECT_NE(std::string(e.what()).find("point_spacing"), std::string::npos);
    }
    CoverageParams params;
    params.max_distance = 1.0;
    params.spacing_multiple = 0.0;
    EXPECT_THROW(MaskUncoveredPixels(map, cloud, cloud, params), ConfigError);
    params.spacing_multiple = 2.0;
    map.inner_radius.clear();
    EXPECT_THROW(MaskUncoveredPixels(map, cloud, cloud, params), InputError);
    map = MeasuredMap();
    cloud.points.emplace_back(std::nanf(""), 0.f, 0.f);
    EXPECT_THROW(MaskUncoveredPixels(map, cloud, cloud, params), InputError);
}

}  // namespace
}  // namespace pipewall
