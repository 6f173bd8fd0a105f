#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

constexpr double kPi = M_PI;

// Test helpers re-derive geometry from first principles instead of calling the model's own
// helpers, so a shared bug cannot hide.
double Wrap(double d) {
    d = std::fmod(d, 2.0 * kPi);
    if (d > kPi) d -= 2.0 * kPi;
    if (d <= -kPi) d += 2.0 * kPi;
    return d;
}

double ThetaOf(const Eigen::Vector3f& p) {
    const double t = std::atan2(static_cast<double>(p.z()), static_cast<double>(p.y()));
    return t < 0.0 ? t + 2.0 * kPi : t;
}

double RadiusOf(const Eigen::Vector3f& p) {
    return std::hypot(static_cast<double>(p.y()), static_cast<double>(p.z()));
}

SynthParams SmallParams() {
    SynthParams p;
    p.length = 60.0;
    p.points = 100000;
    p.outer_pits = 3;
    p.inner_pits = 2;
    p.pit_width_min = 10.0;
    p.pit_width_max = 20.0;
    p.holes = 3;
    p.hole_radius_max = 11.0;
    p.end_outlier_clusters = 6;
    p.mesh_dx = 1.0;
    p.mesh_dtheta_deg = 0.5;
    p.map_dx = 1.0;
    p.map_dtheta_deg = 1.0;
    return p;
}

SynthScan ScanOf(const SynthParams& p, const PipeModel& model) {
    return SampleScan(model, DensityField(p.length, p.density_ratio, p.seed), p);
}

// Möller–Trumbore, double precision; returns the ray parameter or +inf.
double IntersectRay(const Eigen::Vector3d& o, const Eigen::Vector3d& d, const Eigen::Vector3d& a,
                    const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector3d e1 = b - a, e2 = c - a;
    const Eigen::Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-14) return std::numeric_limits<double>::infinity();
    const Eigen::Vector3d s = o - a;
    const double u = s.dot(p) / det;
    const Eigen::Vector3d q = s.cross(e1);
    const double v = d.dot(q) / det;
    const double eps = 1e-12;
    if (u < -eps || v < -eps || u + v > 1.0 + eps) return std::numeric_limits<double>::infinity();
    const double t = e2.dot(q) / det;
    return t > 0.0 ? t : std::numeric_limits<double>::infinity();
}

// Radius where the ray (x, θ) meets `mesh`, by brute force over the triangles near θ.
double MeshRadiusAlongRay(const TriangleMesh& mesh, double x, double theta) {
    const Eigen::Vector3d o(x, 0.0, 0.0), d(0.0, std::cos(theta), std::sin(theta));
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3i& t : mesh.triangles) {
        const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
        if (std::abs(a.x() - x) > 2.0) continue;
        if (std::abs(Wrap(std::atan2(a.z(), a.y()) - theta)) > 0.1) continue;
        best = std::min(best, IntersectRay(o, d, a, mesh.vertices[t[1]].cast<double>(),
                                           mesh.vertices[t[2]].cast<double>()));
    }
    return best;
}

TEST(SynthParams, ValidateNamesTheKey) {
    const auto expect_error = [](auto mutate, const std::string& key) {
        SynthParams p;
        mutate(p);
        try {
            p.Validate();
            ADD_FAILURE() << "no error for " << key;
        } catch (const ConfigError& e) {
            EXPECT_NE(std::string(e.what()).find("synth: " + key), std::string::npos) << e.what();
            EXPECT_NE(std::string(e.what()).find("got"), std::string::npos) << e.what();
        }
    };
    expect_error([](SynthParams& p) { p.length = -1.0; }, "length");
    expect_error([](SynthParams& p) { p.wall = 300.0; }, "wall");
    expect_error([](SynthParams& p) { p.outer_pits = -1; }, "outer_pits");
    expect_error([](SynthParams& p) { p.pit_depth_max = 0.1; }, "pit_depth_max");
    expect_error([](SynthParams& p) { p.pit_width_min = 0.0; }, "pit_width_min");
    expect_error([](SynthParams& p) { p.ovality = 0.7; }, "ovality");
    expect_error([](SynthParams& p) { p.noise = -0.1; }, "noise");
    expect_error([](SynthParams& p) { p.noise = std::nan(""); }, "noise");
    expect_error([](SynthParams& p) { p.points = 0; }, "points");
    expect_error([](SynthParams& p) { p.density_ratio = 0.5; }, "density_ratio");
    expect_error([](SynthParams& p) { p.sparse_outliers = 0.9; }, "sparse_outliers");
    expect_error([](SynthParams& p) { p.hole_radius_max = 150.0; }, "hole_radius_max");
    expect_error([](SynthParams& p) { p.mesh_dx = 0.0; }, "mesh_dx");
    expect_error([](SynthParams& p) { p.map_dtheta_deg = -1.0; }, "map_dtheta_deg");
    EXPECT_NO_THROW(SynthParams{}.Validate());
}

TEST(SynthScan, TooManyOutliersIsAConfigError) {
    SynthParams p = SmallParams();
    p.points = 100;  // the clusters alone need at least 6 × 20 points
    const PipeModel model = MakePipeModel(p);
    EXPECT_THROW(ScanOf(p, model), ConfigError);
}

TEST(MakePipeModel, PitBottomsAreNoSharperThanTheCurvatureLimit) {
    SynthParams p;
    p.pit_depth_min = 3.0;
    p.pit_depth_max = 4.0;
    p.pit_width_min = 5.0;
    p.pit_width_max = 30.0;
    const PipeModel model = MakePipeModel(p);
    int narrow_and_shallow = 0;
    for (const SynthPit& pit : model.pits()) {
        // Curvature radius at the bottom, from a central second difference of the model.
        const double step = 1e-3;
        const double nominal = pit.wall == Wall::kOuter ? p.outer_radius : p.outer_radius - p.wall;
        const double r0 = model.Radius(pit.wall, pit.x, pit.theta);
        const double r_plus = model.Radius(pit.wall, pit.x + step, pit.theta);
        const double r_minus = model.Radius(pit.wall, pit.x - step, pit.theta);
        const double curvature = std::abs(r_plus - 2 * r0 + r_minus) / (step * step);
        EXPECT_LE(curvature, 1.0 / p.pit_min_curvature_radius * (1 + 1e-3)) << pit.width;
        EXPECT_NEAR(std::abs(r0 - nominal), pit.depth, 1e-9);
        narrow_and_shallow += pit.depth < p.pit_depth_min;
    }
    EXPECT_GT(narrow_and_shallow, 0) << "no pit was narrow enough to be clamped";
}

TEST(MakePipeModel, PitsAreInRangeApartAndClamped) {
    SynthParams p;
    p.pit_depth_min = 5.0;
    p.pit_depth_max = 20.0;  // deeper than the wall: must be clamped
    p.ovality = 0.1;
    p.pit_min_curvature_radius = 0.0;  // tested on its own below
    const PipeModel model = MakePipeModel(p);
    ASSERT_EQ(model.pits().size(), 10u);
    const double clamp = p.wall - p.min_wall_fraction * p.wall / (1.0 - p.ovality);
    int clamped = 0;
    for (std::size_t a = 0; a < model.pits().size(); ++a) {
        const SynthPit& pit = model.pits()[a];
        EXPECT_EQ(pit.wall, a < 6 ? Wall::kOuter : Wall::kInner);
        EXPECT_GE(pit.depth, p.pit_depth_min);
        EXPECT_LE(pit.depth, clamp + 1e-12);
        clamped += pit.depth == clamp;
        EXPECT_GE(pit.width, p.pit_width_min);
        EXPECT_LE(pit.width, p.pit_width_max);
        EXPECT_GE(pit.x, 0.0);
        EXPECT_LE(pit.x, p.length);
        for (std::size_t b = 0; b < a; ++b) {
            const SynthPit& o = model.pits()[b];
            const double arc = (p.outer_radius - p.wall) * Wrap(pit.theta - o.theta);
            EXPECT_GE(std::hypot(pit.x - o.x, arc), 0.5 * (pit.width + o.width));
        }
    }
    EXPECT_GT(clamped, 0);
    // The thinnest wall anywhere stays at the floor.
    double thinnest = std::numeric_limits<double>::infinity();
    for (const SynthPit& pit : model.pits()) {
        for (double dt : {-0.01, 0.0, 0.01}) {
            thinnest = std::min(thinnest, model.Thickness(pit.x, pit.theta + dt));
        }
    }
    EXPECT_GE(thinnest, p.min_wall_fraction * p.wall - 1e-9);
}

TEST(PipeModel, PitDeepestPointHasTheRequestedDepth) {
    const double r_o = 275.0, wall = 12.0;
    const SynthPit outer{Wall::kOuter, 30.0, 1.0, 2.5, 12.0};
    const SynthPit inner{Wall::kInner, 40.0, 4.0, 1.5, 8.0};
    const PipeModel model(80.0, r_o, wall, 0.0, {outer, inner}, {});
    // Search a fine grid around each centre for the extreme radius.
    for (const SynthPit& pit : {outer, inner}) {
        const double nominal = pit.wall == Wall::kOuter ? r_o : r_o - wall;
        double deepest = 0.0, at_x = 0.0, at_t = 0.0;
        for (double dx = -8.0; dx <= 8.0; dx += 0.05) {
            for (double arc = -8.0; arc <= 8.0; arc += 0.05) {
                const double t = pit.theta + arc / nominal;
                const double depth = std::abs(model.Radius(pit.wall, pit.x + dx, t) - nominal);
                if (depth > deepest) {
                    deepest = depth;
                    at_x = dx;
                    at_t = arc;
                }
            }
        }
        EXPECT_NEAR(deepest, pit.depth, 1e-9);
        EXPECT_NEAR(at_x, 0.0, 1e-9);
        EXPECT_NEAR(at_t, 0.0, 1e-9);
        // Compact support: nominal radius at and beyond half the width.
        EXPECT_EQ(model.Radius(pit.wall, pit.x + 0.5 * pit.width, pit.theta), nominal);
        // Half depth where (1 − u)³ = 1/2.
        const double s_half = 0.5 * pit.width * std::sqrt(1.0 - std::cbrt(0.5));
        EXPECT_NEAR(std::abs(model.Radius(pit.wall, pit.x + s_half, pit.theta) - nominal),
                    0.5 * pit.depth, 1e-9);
    }
    EXPECT_NEAR(model.Thickness(outer.x, outer.theta), wall - outer.depth, 1e-12);
    EXPECT_NEAR(model.Thickness(inner.x, inner.theta), wall - inner.depth, 1e-12);
}

TEST(PipeModel, GradientAndNormalMatchFiniteDifferences) {
    const PipeModel model(
        80.0, 275.0, 12.0, 0.05,
        {{Wall::kOuter, 30.0, 1.0, 2.5, 12.0}, {Wall::kInner, 40.0, 4.0, 1.5, 8.0}}, {});
    const double h = 1e-6;
    for (Wall wall : {Wall::kOuter, Wall::kInner}) {
        for (double x : {27.0, 31.0, 38.5, 41.0}) {
            for (double t : {0.99, 1.01, 3.99, 4.005}) {
                const Eigen::Vector3d g = model.RadiusAndGradient(wall, x, t);
                EXPECT_NEAR(g[0], model.Radius(wall, x, t), 1e-12);
                const double gx =
                    (model.Radius(wall, x + h, t) - model.Radius(wall, x - h, t)) / (2 * h);
                const double gt =
                    (model.Radius(wall, x, t + h) - model.Radius(wall, x, t - h)) / (2 * h);
                EXPECT_NEAR(g[1], gx, 1e-5);
                EXPECT_NEAR(g[2], gt, 1e-4);
                // The normal is perpendicular to both surface tangents and on the right side.
                const Eigen::Vector3d n = model.SurfaceNormal(wall, x, t);
                const Eigen::Vector3d tx =
                    model.SurfacePoint(wall, x + h, t) - model.SurfacePoint(wall, x - h, t);
                const Eigen::Vector3d tt =
                    model.SurfacePoint(wall, x, t + h) - model.SurfacePoint(wall, x, t - h);
                EXPECT_NEAR(n.dot(tx.normalized()), 0.0, 1e-6);
                EXPECT_NEAR(n.dot(tt.normalized()), 0.0, 1e-6);
                const double radial = n.dot(Eigen::Vector3d(0.0, std::cos(t), std::sin(t)));
                EXPECT_GT(wall == Wall::kOuter ? radial : -radial, 0.0);
            }
        }
    }
}

TEST(SampleScan, WallPointsLieOnTheModelWithinTheNoise) {
    SynthParams p = SmallParams();
    p.ovality = 0.03;
    const PipeModel model = MakePipeModel(p);
    const SynthScan scan = ScanOf(p, model);
    ASSERT_EQ(static_cast<std::int64_t>(scan.cloud.size()), p.points);
    double sum = 0.0, sum2 = 0.0;
    std::int64_t n = 0;
    for (std::int64_t k = 0; k < scan.outer_points + scan.inner_points; ++k) {
        const Wall wall = k < scan.outer_points ? Wall::kOuter : Wall::kInner;
        const Eigen::Vector3f& q = scan.cloud.points[k];
        const double x = q.x(), t = ThetaOf(q);
        const Eigen::Vector3d g = model.RadiusAndGradient(wall, x, t);
        // Radial offset × cos(normal, radial) is the normal offset to first order.
        const double cos_normal =
            1.0 / std::sqrt(1.0 + g[1] * g[1] + (g[2] / g[0]) * (g[2] / g[0]));
        const double residual = (RadiusOf(q) - g[0]) * cos_normal;
        sum += residual;
        sum2 += residual * residual;
        ++n;
    }
    const double mean = sum / n;
    const double std_dev = std::sqrt(sum2 / n - mean * mean);
    EXPECT_LT(std::abs(mean), 5.0 * p.noise / std::sqrt(static_cast<double>(n)) + 1e-4);
    EXPECT_NEAR(std_dev, p.noise, 0.02 * p.noise);
}

TEST(SampleScan, NoiselessPointsAreExactlyOnTheWalls) {
    SynthParams p = SmallParams();
    p.noise = 0.0;
    const PipeModel model = MakePipeModel(p);
    const SynthScan scan = ScanOf(p, model);
    double worst = 0.0;
    for (std::int64_t k = 0; k < scan.outer_points + scan.inner_points; ++k) {
        const Wall wall = k < scan.outer_points ? Wall::kOuter : Wall::kInner;
        const Eigen::Vector3f& q = scan.cloud.points[k];
        worst = std::max(worst, std::abs(RadiusOf(q) - model.Radius(wall, q.x(), ThetaOf(q))));
    }
    EXPECT_LT(worst, 1e-3);  // float32 rounding at ~275 mm, amplified by pit slopes
}

TEST(SampleScan, NoPointsInsideHoles) {
    SynthParams p = SmallParams();
    p.noise = 0.0;
    p.holes = 4;
    const PipeModel model = MakePipeModel(p);
    ASSERT_EQ(model.holes().size(), 4u);
    const SynthScan scan = ScanOf(p, model);
    std::vector<int> inside(model.holes().size(), 0), rim(model.holes().size(), 0);
    for (std::int64_t k = 0; k < scan.outer_points + scan.inner_points; ++k) {
        const Wall wall = k < scan.outer_points ? Wall::kOuter : Wall::kInner;
        const Eigen::Vector3f& q = scan.cloud.points[k];
        for (std::size_t h = 0; h < model.holes().size(); ++h) {
            const SynthHole& hole = model.holes()[h];
            if (hole.wall != wall) continue;
            const double nominal = wall == Wall::kOuter ? p.outer_radius : p.outer_radius - p.wall;
            const double s = std::hypot(q.x() - hole.x, nominal * Wrap(ThetaOf(q) - hole.theta));
            inside[h] += s < hole.radius - 1e-3;
            rim[h] += s >= hole.radius && s < hole.radius + 2.0;
        }
    }
    for (std::size_t h = 0; h < model.holes().size(); ++h) {
        EXPECT_EQ(inside[h], 0) << "hole " << h;
        EXPECT_GT(rim[h], 10) << "hole " << h << " has no scanned rim";
        EXPECT_EQ(model.holes()[h].wall, h % 2 == 0 ? Wall::kOuter : Wall::kInner);
    }
    // Stratified radii: hole 0 is the smallest, fillable by paper §5.1 (diameter < 10 mm).
    EXPECT_LT(2.0 * model.holes()[0].radius, 10.0);
}

TEST(SampleScan, OutlierCountsAreAsRequested) {
    SynthParams p = SmallParams();
    p.sparse_outliers = 0.01;
    const PipeModel model = MakePipeModel(p);
    const SynthScan scan = ScanOf(p, model);
    ASSERT_EQ(scan.clusters.size(), 6u);
    EXPECT_EQ(scan.sparse_points, 1000);
    std::int64_t cluster_total = 0;
    for (const SynthCluster& c : scan.clusters) {
        EXPECT_GE(c.count, 20);
        EXPECT_LE(c.count, 300);
        cluster_total += c.count;
    }
    EXPECT_EQ(scan.cluster_points, cluster_total);
    EXPECT_EQ(scan.outer_points + scan.inner_points + scan.cluster_points + scan.sparse_points,
              p.points);
    ASSERT_EQ(static_cast<std::int64_t>(scan.cloud.size()), p.points);

    int beyond = 0, off_wall = 0;
    std::int64_t k = scan.outer_points + scan.inner_points;
    for (const SynthCluster& c : scan.clusters) {
        const double x = c.centre.x();
        const double theta = std::atan2(c.centre.z(), c.centre.y());
        const double r = std::hypot(c.centre.y(), c.centre.z());
        switch (c.kind) {
            case ClusterKind::kBeyondEnd:
                ++beyond;
                EXPECT_TRUE(x < 0.0 || x > p.length) << x;
                break;
            case ClusterKind::kOffOuterWall:
                ++off_wall;
                EXPECT_TRUE(x > 0.0 && x < p.length && (x < 11.0 || x > p.length - 11.0)) << x;
                EXPECT_GE(r - model.OuterRadius(x, theta), 3.0 - 1e-9);
                break;
            case ClusterKind::kOffInnerWall:
                ++off_wall;
                EXPECT_TRUE(x > 0.0 && x < p.length && (x < 11.0 || x > p.length - 11.0)) << x;
                EXPECT_GE(model.InnerRadius(x, theta) - r, 3.0 - 1e-9);
                break;
        }
        // Every point of the blob within 7 σ of its centre (a Gaussian never gets there by chance).
        for (std::int64_t e = k + c.count; k < e; ++k) {
            EXPECT_LT((scan.cloud.points[k].cast<double>() - c.centre).norm(), 7.0 * c.sigma);
        }
    }
    EXPECT_EQ(beyond, 2);
    EXPECT_EQ(off_wall, 4);
    // Sparse outliers fill the padded box uniformly: check the box and the mean.
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    for (; k < p.points; ++k) {
        const Eigen::Vector3f& q = scan.cloud.points[k];
        EXPECT_TRUE((q.array() >= scan.sparse_box.min.array()).all() &&
                    (q.array() <= scan.sparse_box.max.array()).all());
        mean += q.cast<double>();
    }
    mean /= static_cast<double>(scan.sparse_points);
    const Eigen::Vector3d centre =
        (0.5 * (scan.sparse_box.min + scan.sparse_box.max)).cast<double>();
    const Eigen::Vector3d extent = (scan.sparse_box.max - scan.sparse_box.min).cast<double>();
    EXPECT_LE(scan.sparse_box.min.x(), -5.0f);
    EXPECT_GE(scan.sparse_box.max.y(), static_cast<float>(p.outer_radius));
    for (int a = 0; a < 3; ++a) {
        // The std of a uniform mean is extent / √(12 n); allow 5 of them.
        EXPECT_NEAR(mean[a], centre[a], 5.0 * extent[a] / std::sqrt(12.0 * scan.sparse_points));
    }
}

TEST(SampleScan, DensityRatioMatchesTheRequest) {
    SynthParams p;
    p.length = 100.0;
    p.points = 200000;
    p.outer_pits = p.inner_pits = 0;
    p.holes = 0;
    p.end_outlier_clusters = 0;
    p.sparse_outliers = 0.0;
    p.noise = 0.0;
    p.density_ratio = 3.0;
    const PipeModel model = MakePipeModel(p);
    const DensityField density(p.length, p.density_ratio, p.seed);
    const SynthScan scan = SampleScan(model, density, p);

    // The field itself spans exactly [1, ratio] on the pipe.
    double field_min = 1e9, field_max = 0.0;
    for (int i = 0; i <= 200; ++i) {
        for (int j = 0; j < 360; ++j) {
            const double v = density(p.length * i / 200.0, 2.0 * kPi * j / 360.0);
            field_min = std::min(field_min, v);
            field_max = std::max(field_max, v);
        }
    }
    EXPECT_NEAR(field_min, 1.0, 0.01);
    EXPECT_NEAR(field_max, p.density_ratio, 0.03);

    // Points per area in bins (both walls pooled: the same density on both) against the
    // field averaged over each bin.
    constexpr int kBx = 8, kBt = 12;
    std::vector<double> count(kBx * kBt, 0.0), expected(kBx * kBt, 0.0);
    for (std::int64_t k = 0; k < scan.outer_points + scan.inner_points; ++k) {
        const Eigen::Vector3f& q = scan.cloud.points[k];
        const int bx = std::min(kBx - 1, static_cast<int>(q.x() / p.length * kBx));
        const int bt = std::min(kBt - 1, static_cast<int>(ThetaOf(q) / (2 * kPi) * kBt));
        count[bx * kBt + bt] += 1.0;
    }
    for (int b = 0; b < kBx * kBt; ++b) {
        const int bx = b / kBt, bt = b % kBt;
        for (int u = 0; u < 10; ++u) {
            for (int v = 0; v < 10; ++v) {
                expected[b] += density(p.length * (bx + (u + 0.5) / 10) / kBx,
                                       2 * kPi * (bt + (v + 0.5) / 10) / kBt);
            }
        }
    }
    double total_expected = 0.0;
    for (double e : expected) total_expected += e;
    double measured_min = 1e18, measured_max = 0.0, expected_min = 1e18, expected_max = 0.0;
    for (int b = 0; b < kBx * kBt; ++b) {
        const double mean = expected[b] / total_expected * (scan.outer_points + scan.inner_points);
        EXPECT_NEAR(count[b], mean, 5.0 * std::sqrt(mean)) << "bin " << b;
        measured_min = std::min(measured_min, count[b]);
        measured_max = std::max(measured_max, count[b]);
        expected_min = std::min(expected_min, expected[b]);
        expected_max = std::max(expected_max, expected[b]);
    }
    // Bins equal in area (no pits, no ovality), so the count ratio is the density ratio.
    EXPECT_NEAR(measured_max / measured_min, expected_max / expected_min,
                0.12 * expected_max / expected_min);
    EXPECT_GT(measured_max / measured_min, 0.7 * p.density_ratio);
    EXPECT_LT(measured_max / measured_min, 1.15 * p.density_ratio);
    // Walls split by area: R_o0 / R_i0.
    EXPECT_NEAR(static_cast<double>(scan.outer_points) / scan.inner_points,
                p.outer_radius / (p.outer_radius - p.wall), 0.02);
}

TEST(SampleScan, PointsFollowTheAreaOfSteepPits) {
    // Uniform density: the points in a steep pit's support follow its true (larger) area.
    SynthParams p;
    p.length = 40.0;
    p.points = 200000;
    p.density_ratio = 1.0;
    p.noise = 0.0;
    p.end_outlier_clusters = 0;
    p.sparse_outliers = 0.0;
    const double r_o = p.outer_radius;
    const SynthPit pit{Wall::kOuter, 20.0, 1.0, 4.0, 6.0};
    const PipeModel model(p.length, r_o, p.wall, 0.05, {pit}, {});
    const SynthScan scan = SampleScan(model, DensityField(p.length, 1.0, p.seed), p);
    const double h = 0.5 * pit.width;
    const auto in_support = [&](double x, double t) {
        return std::hypot(x - pit.x, r_o * Wrap(t - pit.theta)) < h;
    };
    std::int64_t inside = 0;
    for (std::int64_t k = 0; k < scan.outer_points; ++k) {
        const Eigen::Vector3f& q = scan.cloud.points[k];
        inside += in_support(q.x(), ThetaOf(q));
    }
    // Area by the cross product of finite-difference tangents, midpoint rule.
    const auto area = [&](double x0, double x1, double t0, double t1, int n, bool support_only) {
        double total = 0.0;
        const double dx = (x1 - x0) / n, dt = (t1 - t0) / n, e = 1e-6;
        for (int i = 0; i < n; ++i) {
            for (int j = 0; j < n; ++j) {
                const double x = x0 + (i + 0.5) * dx, t = t0 + (j + 0.5) * dt;
                if (support_only && !in_support(x, t)) continue;
                const Eigen::Vector3d tx = (model.SurfacePoint(Wall::kOuter, x + e, t) -
                                            model.SurfacePoint(Wall::kOuter, x - e, t)) /
                                           (2 * e);
                const Eigen::Vector3d tt = (model.SurfacePoint(Wall::kOuter, x, t + e) -
                                            model.SurfacePoint(Wall::kOuter, x, t - e)) /
                                           (2 * e);
                total += tx.cross(tt).norm() * dx * dt;
            }
        }
        return total;
    };
    const double support =
        area(pit.x - h, pit.x + h, pit.theta - h / r_o, pit.theta + h / r_o, 400, true);
    const double whole = area(0.0, p.length, 0.0, 2 * kPi, 1000, false);
    const double flat = kPi * h * h;
    ASSERT_GT(support, 1.5 * flat);  // the pit really is steep
    const double expected = scan.outer_points * support / whole;
    EXPECT_NEAR(inside, expected, 5.0 * std::sqrt(expected));
}

TEST(SampleScan, DeterministicForASeedAndThreadCount) {
    SynthParams p = SmallParams();
    p.points = 150000;  // several chunks
    const PipeModel model = MakePipeModel(p);
    const SynthScan a = ScanOf(p, model);
    SynthScan single;
    {
        tbb::global_control one_thread(tbb::global_control::max_allowed_parallelism, 1);
        single = ScanOf(p, model);
    }
    ASSERT_EQ(a.cloud.points.size(), single.cloud.points.size());
    EXPECT_TRUE(a.cloud.points == single.cloud.points);
    EXPECT_EQ(a.outer_points, single.outer_points);

    SynthParams q = p;
    q.seed = 2;
    const PipeModel other = MakePipeModel(q);
    EXPECT_NE(other.pits()[0].x, model.pits()[0].x);
    const SynthScan b = ScanOf(q, other);
    EXPECT_FALSE(a.cloud.points == b.cloud.points);
}

TEST(TessellateWall, VerticesLieOnTheAnalyticSurface) {
    SynthParams p = SmallParams();
    p.ovality = 0.04;
    p.holes = 0;
    const PipeModel model = MakePipeModel(p);
    for (Wall wall : {Wall::kOuter, Wall::kInner}) {
        const TriangleMesh mesh = TessellateWall(model, wall, 1.0, 0.5);
        EXPECT_EQ(mesh.vertices.size(), 61u * 720u);
        EXPECT_EQ(mesh.triangles.size(), 2u * 60u * 720u);
        double worst = 0.0, x_min = 1e9, x_max = -1e9;
        for (const Eigen::Vector3f& v : mesh.vertices) {
            worst = std::max(worst, std::abs(RadiusOf(v) - model.Radius(wall, v.x(), ThetaOf(v))));
            x_min = std::min(x_min, static_cast<double>(v.x()));
            x_max = std::max(x_max, static_cast<double>(v.x()));
        }
        EXPECT_LT(worst, 2e-4);  // float32 rounding only
        EXPECT_EQ(x_min, 0.0);
        EXPECT_NEAR(x_max, p.length, 1e-5);
    }
}

TEST(TessellateWall, NormalsPointAwayFromTheAxisOnTheOuterWall) {
    SynthParams p = SmallParams();
    p.pit_depth_max = 6.0;
    const PipeModel model = MakePipeModel(p);
    for (Wall wall : {Wall::kOuter, Wall::kInner}) {
        const TriangleMesh mesh = TessellateWall(model, wall, 1.0, 1.0);
        int wrong = 0;
        for (const Eigen::Vector3i& t : mesh.triangles) {
            const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
            const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
            const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
            const Eigen::Vector3d n = (b - a).cross(c - a);
            const Eigen::Vector3d centroid = (a + b + c) / 3.0;
            const Eigen::Vector3d radial(0.0, centroid.y(), centroid.z());
            const double side = n.dot(radial);
            wrong += wall == Wall::kOuter ? side <= 0.0 : side >= 0.0;
        }
        EXPECT_EQ(wrong, 0) << (wall == Wall::kOuter ? "outer" : "inner");
    }
}

TEST(TessellateWall, ChordErrorIsBoundedByTheFormula) {
    // No pits: the error along a ray is the polygon-in-circle sagitta r(1 − cos(Δθ/2)) ≈ rΔθ²/8,
    // reached mid-way between vertex columns.
    const double r_o = 275.0, dtheta_deg = 2.0;
    const PipeModel plain(10.0, r_o, 12.0, 0.0, {}, {});
    const TriangleMesh mesh = TessellateWall(plain, Wall::kOuter, 0.5, dtheta_deg);
    const double dt = dtheta_deg * kPi / 180.0;
    const double bound = r_o * dt * dt / 8.0;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> ux(0.2, 9.8), ut(0.0, 2 * kPi);
    double worst = 0.0;
    for (int k = 0; k < 300; ++k) {
        const double x = ux(rng), t = ut(rng);
        worst = std::max(worst, std::abs(MeshRadiusAlongRay(mesh, x, t) - r_o));
    }
    EXPECT_LE(worst, bound * 1.01 + 1e-4);
    EXPECT_GE(worst, bound * 0.8);
    const double mid = (0.5 + 7) * dt;  // halfway between two vertex columns
    EXPECT_NEAR(r_o - MeshRadiusAlongRay(mesh, 5.1, mid), r_o * (1 - std::cos(dt / 2)), 1e-4);

    // With pits the interpolation adds M·(Δx² + (RΔθ)²)/8, M = max |second derivative| = 6d/h².
    const SynthPit pit{Wall::kOuter, 5.0, 1.0, 2.0, 8.0};
    const PipeModel pitted(10.0, r_o, 12.0, 0.0, {pit}, {});
    const double dx = 0.5, dt2 = 0.5 * kPi / 180.0;
    const TriangleMesh pit_mesh = TessellateWall(pitted, Wall::kOuter, dx, 0.5);
    const double h = 0.5 * pit.width;
    const double pit_bound = r_o * dt2 * dt2 / 8.0 +
                             6.0 * pit.depth / (h * h) * (dx * dx + std::pow(r_o * dt2, 2)) / 8.0;
    double pit_worst = 0.0;
    std::uniform_real_distribution<double> around(-h, h);
    for (int k = 0; k < 300; ++k) {
        const double x = pit.x + around(rng), t = pit.theta + around(rng) / r_o;
        pit_worst = std::max(
            pit_worst, std::abs(MeshRadiusAlongRay(pit_mesh, x, t) - pitted.OuterRadius(x, t)));
    }
    EXPECT_LE(pit_worst, pit_bound);
}

TEST(TessellateWall, HolesAreCutFromTheirWallOnly) {
    const SynthHole hole{Wall::kInner, 20.0, 2.0, 6.0};
    const PipeModel model(40.0, 275.0, 12.0, 0.0, {}, {hole});
    const TriangleMesh outer = TessellateWall(model, Wall::kOuter, 0.5, 0.5);
    const TriangleMesh inner = TessellateWall(model, Wall::kInner, 0.5, 0.5);
    EXPECT_EQ(outer.triangles.size(), 2u * 80u * 720u);
    const auto area = [](const TriangleMesh& m) {
        double total = 0.0;
        for (const Eigen::Vector3i& t : m.triangles) {
            const Eigen::Vector3d a = m.vertices[t[0]].cast<double>();
            total += 0.5 * (m.vertices[t[1]].cast<double>() - a)
                               .cross(m.vertices[t[2]].cast<double>() - a)
                               .norm();
        }
        return total;
    };
    const double r_i = 263.0;
    const double full = 2 * kPi * r_i * 40.0;
    // Only triangles wholly inside the disk are cut, so the cut area lies between the disk
    // shrunk by one cell diagonal and the disk itself.
    const double cell_diagonal = std::hypot(0.5, r_i * 0.5 * kPi / 180.0);
    const double removed = full - area(inner);
    EXPECT_LE(removed, kPi * hole.radius * hole.radius * 1.001);
    EXPECT_GE(removed, kPi * std::pow(hole.radius - cell_diagonal, 2));
    for (const Eigen::Vector3i& t : inner.triangles) {
        for (int c = 0; c < 3; ++c) ASSERT_LT(t[c], static_cast<int>(inner.vertices.size()));
    }
    int near_centre = 0;
    for (const Eigen::Vector3f& v : inner.vertices) {
        // A kept triangle's centroid is outside the disk; its vertices lie within one cell
        // diagonal (2.4 mm here) of that centroid.
        near_centre += std::hypot(v.x() - hole.x, r_i * Wrap(ThetaOf(v) - hole.theta)) < 3.5;
    }
    EXPECT_EQ(near_centre, 0);
}

TEST(TruthMap, ValuesEqualTheModelAtPixelCentres) {
    SynthParams p = SmallParams();
    p.ovality = 0.02;
    const PipeModel model = MakePipeModel(p);
    const MapGrid grid = GridCovering(0.0, p.length, 1.0, 1.0);
    const ThicknessMap map = TruthMap(model, grid);
    ASSERT_EQ(map.thickness.size(), grid.size());
    ASSERT_EQ(map.hole_mask.size(), grid.size());
    EXPECT_NEAR(grid.X(0), 0.5, 1e-12);
    std::size_t holes = 0;
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const double x = grid.X(i), t = grid.Theta(j);
            const std::size_t k = grid.Index(i, j);
            // Independent formula: (wall − P_o − P_i)(1 + ε cos 2θ).
            double pits = 0.0;
            for (const SynthPit& pit : model.pits()) {
                const double nominal =
                    pit.wall == Wall::kOuter ? p.outer_radius : p.outer_radius - p.wall;
                const double s = std::hypot(x - pit.x, nominal * Wrap(t - pit.theta));
                const double h = 0.5 * pit.width;
                if (s < h) pits += pit.depth * std::pow(1 - s * s / (h * h), 3);
            }
            const double expected = (p.wall - pits) * (1 + p.ovality * std::cos(2 * t));
            ASSERT_NEAR(map.thickness[k], expected, 2e-5) << i << "," << j;
            EXPECT_NEAR(map.outer_radius[k] - map.inner_radius[k], map.thickness[k], 1e-4);
            bool in_hole = false;
            for (const SynthHole& hole : model.holes()) {
                const double nominal =
                    hole.wall == Wall::kOuter ? p.outer_radius : p.outer_radius - p.wall;
                in_hole |= std::hypot(x - hole.x, nominal * Wrap(t - hole.theta)) < hole.radius;
            }
            EXPECT_EQ(map.hole_mask[k] != 0, in_hole);
            holes += in_hole;
            EXPECT_TRUE(std::isfinite(map.thickness[k]));
        }
    }
    EXPECT_GT(holes, 0u);
}

TEST(GenerateSynthPipe, AssemblesConsistentParts) {
    SynthParams p = SmallParams();
    p.points = 50000;
    const SynthPipe pipe = GenerateSynthPipe(p);
    EXPECT_EQ(static_cast<std::int64_t>(pipe.scan.cloud.size()), p.points);
    EXPECT_EQ(pipe.walls.triangles.size(),
              pipe.outer_wall.triangles.size() + pipe.inner_wall.triangles.size());
    EXPECT_EQ(pipe.walls.vertices.size(),
              pipe.outer_wall.vertices.size() + pipe.inner_wall.vertices.size());
    EXPECT_TRUE(pipe.truth.grid == GridCovering(0.0, p.length, p.map_dx, p.map_dtheta_deg));
    // The inner wall's triangles follow the outer wall's, re-indexed.
    const Eigen::Vector3i first_inner = pipe.walls.triangles[pipe.outer_wall.triangles.size()];
    EXPECT_EQ(first_inner,
              pipe.inner_wall.triangles[0] +
                  Eigen::Vector3i::Constant(static_cast<int>(pipe.outer_wall.vertices.size())));
    const std::string json = SynthReportJson(pipe);
    EXPECT_NE(json.find("\"outer_pits\": 3"), std::string::npos);
    EXPECT_NE(json.find("\"pits\""), std::string::npos);
    EXPECT_NE(json.find("\"clusters\""), std::string::npos);
}

}  // namespace
}  // namespace pipewall
