#include "pipewall/recon/rimls.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "pipewall/error.h"
#include "pipewall/recon/normals.h"
#include "pipewall/recon/wall_points.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

// Jittered 1 mm lattice on z = 0 over [0, size]^2 with normals +z and Gaussian noise along z.
PointCloud SamplePlane(double size, double spacing, double noise, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> jitter(-0.5, 0.5);
    std::normal_distribution<double> gauss(0.0, noise > 0 ? noise : 1.0);
    PointCloud cloud;
    const int n = static_cast<int>(size / spacing);
    for (int i = 0; i <= n; ++i)
        for (int j = 0; j <= n; ++j) {
            const double x = (i + jitter(rng)) * spacing, y = (j + jitter(rng)) * spacing;
            const double z = noise > 0 ? gauss(rng) : 0.0;
            cloud.points.emplace_back(float(x), float(y), float(z));
            cloud.normals.emplace_back(0.0f, 0.0f, 1.0f);
        }
    return cloud;
}

struct ErrorStats {
    double mean = 0.0;
    double max = 0.0;
    std::size_t count = 0;
    std::size_t undefined = 0;
};

test::PipeSpec Cylinder(double noise) {
    test::PipeSpec spec;
    spec.inner = false;
    spec.length = 60.0;
    spec.noise = noise;
    spec.seed = 7;
    return spec;
}

// |f - signed distance| at +-offset from the analytic cylinder, interior rows only.
ErrorStats CylinderFieldError(const RimlsField& field, const test::PipeSpec& spec, double offset) {
    ErrorStats s;
    for (double x = 10.0; x <= spec.length - 10.0; x += 0.37)
        for (double t = 0.0; t < 2.0 * test::kPi; t += 0.0123)
            for (double sign : {-1.0, 1.0}) {
                const double r = spec.r_outer + sign * offset;
                double f;
                if (!field.Evaluate({x, r * std::cos(t), r * std::sin(t)}, f, nullptr)) {
                    ++s.undefined;
                    continue;
                }
                const double e = std::abs(f - sign * offset);
                s.mean += e;
                s.max = std::max(s.max, e);
                ++s.count;
            }
    s.mean /= double(std::max<std::size_t>(1, s.count));
    return s;
}

TEST(RimlsField, ExactOnPerfectPlaneWithUnitResidualWeight) {
    const RimlsField field(SamplePlane(30.0, 1.0, 0.0, 1));
    for (double z : {-0.8, -0.3, 0.0, 0.25, 0.9}) {
        RimlsEvaluation e;
        ASSERT_TRUE(field.EvaluateDetailed({15.2, 14.7, z}, e));
        EXPECT_NEAR(e.value, z, 1e-9);
        EXPECT_NEAR((e.gradient - Eigen::Vector3d::UnitZ()).norm(), 0.0, 1e-9);
        // Every tangent-plane residual equals f: the residual weight is exactly 1 ...
        EXPECT_DOUBLE_EQ(e.min_residual_weight, 1.0);
        EXPECT_DOUBLE_EQ(e.min_normal_weight, 1.0);
        // ... and the refit converges after the first reweighted pass.
        EXPECT_EQ(e.iterations, 2);
    }
}

TEST(RimlsField, SamplesOutsideTheirSupportContributeNothing) {
    // A second patch 5 mm above, normals reversed: its balls never reach the queries, but an
    // unclamped (1 - d^2/rho^2)^4 would give it weights of ~100 there.
    RimlsParams params;
    params.h_clamp_low_percentile = 0.0;
    params.h_clamp_high_percentile = 100.0;
    const PointCloud a = SamplePlane(20.0, 1.0, 0.0, 2);
    PointCloud both = a;
    for (const auto& p : SamplePlane(20.0, 1.0, 0.0, 3).points) {
        both.points.emplace_back(p.x(), p.y(), 5.0f);
        both.normals.emplace_back(0.0f, 0.0f, -1.0f);
    }
    const RimlsField alone(a, params), together(both, params);
    ASSERT_LT(together.max_support_radius(), 5.0 - 0.4);
    for (double z : {-0.4, 0.1, 0.4}) {
        RimlsEvaluation ea, eb;
        ASSERT_TRUE(alone.EvaluateDetailed({10.1, 9.6, z}, ea));
        ASSERT_TRUE(together.EvaluateDetailed({10.1, 9.6, z}, eb));
        EXPECT_EQ(ea.neighbors, eb.neighbors);
        EXPECT_NEAR(ea.value, eb.value, 1e-12);
    }
}

TEST(RimlsField, ResidualWeightRejectsAnOffsetSample) {
    // Samples lifted 1.5 mm off a perfect plane: the residual weight must discount it, plain
    // IMLS (one pass) and RIMLS without sigma_r must not.
    PointCloud cloud = SamplePlane(30.0, 1.0, 0.0, 4);
    std::size_t lifted = 0;
    for (std::size_t i = 0; i < cloud.size(); ++i)
        if ((cloud.points[i] - Eigen::Vector3f(15, 15, 0)).norm() < 0.71f) {
            cloud.points[i].z() = 1.5f;
            ++lifted;
        }
    ASSERT_GE(lifted, 1u);
    RimlsParams robust, no_residual, imls;
    no_residual.sigma_r = 0.0;
    imls.max_fitting_iterations = 1;
    const RimlsField f_robust(cloud, robust), f_plain(cloud, no_residual), f_imls(cloud, imls);
    RimlsEvaluation er, ep, ei;
    ASSERT_TRUE(f_robust.EvaluateDetailed({15.0, 15.0, 0.1}, er));
    ASSERT_TRUE(f_plain.EvaluateDetailed({15.0, 15.0, 0.1}, ep));
    ASSERT_TRUE(f_imls.EvaluateDetailed({15.0, 15.0, 0.1}, ei));
    EXPECT_LT(er.min_residual_weight, 0.5);
    EXPECT_DOUBLE_EQ(ep.min_residual_weight, 1.0);
    const double err_robust = std::abs(er.value - 0.1), err_plain = std::abs(ep.value - 0.1),
                 err_imls = std::abs(ei.value - 0.1);
    EXPECT_GT(err_imls, 0.02);
    EXPECT_NEAR(err_plain, err_imls, 1e-9);  // same normals everywhere: the normal weight is 1
    EXPECT_LT(err_robust, 0.7 * err_imls);
}

TEST(RimlsField, NoisyPlaneMatchesSignedDistance) {
    const RimlsField field(SamplePlane(60.0, 1.0, 0.05, 5));
    ErrorStats s;
    for (double x = 5.0; x <= 55.0; x += 0.29)
        for (double y = 5.0; y <= 55.0; y += 0.31)
            for (double z : {-0.5, 0.5}) {
                double f;
                ASSERT_TRUE(field.Evaluate({x, y, z}, f, nullptr));
                const double e = std::abs(f - z);
                s.mean += e, s.max = std::max(s.max, e), ++s.count;
            }
    s.mean /= double(s.count);
    std::printf(
        "plane sigma 0.05: |f - d| mean %.4f max %.4f mm over %zu queries, mean h %.3f, spacing "
        "%.3f\n",
        s.mean, s.max, s.count, field.mean_h(), field.mean_spacing());
    // sigma 0.05 averaged by t^4 weights over ~16 neighbours (~6 effective):
    // E|err| ~ 0.8 sigma / sqrt(6) = 0.016 mm; measured 0.017 mean / 0.077 max.
    EXPECT_LT(s.mean, 0.02);
    EXPECT_LT(s.max, 0.15);
    // k = 16 samples fill a disc of area ~16 s^2, so h = d_16 / 2 ~ 1.13 s (RIMLS.md 1.1).
    EXPECT_NEAR(field.mean_h(), 1.13, 0.1);
}

TEST(RimlsField, NoisyCylinderMatchesSignedDistance) {
    const test::PipeSpec spec = Cylinder(0.05);
    const RimlsField field(test::SamplePipe(spec).cloud);
    const ErrorStats s = CylinderFieldError(field, spec, 0.5);
    std::printf("cylinder sigma 0.05: |f - d| mean %.4f max %.4f mm over %zu queries\n", s.mean,
                s.max, s.count);
    EXPECT_EQ(s.undefined, 0u);
    // Same noise average as on the plane (measured 0.017 mean / 0.099 max); the curvature bias,
    // ~rho^2 / (2 R) weighted, stays below 0.005 mm (noise-free projection test).
    EXPECT_LT(s.mean, 0.02);
    EXPECT_LT(s.max, 0.15);
}

TEST(RimlsField, ProjectLandsOnTheAnalyticCylinder) {
    const test::PipeSpec spec = Cylinder(0.0);
    const RimlsField field(test::SamplePipe(spec).cloud);
    double worst = 0.0, worst_normal = 0.0;
    int count = 0;
    for (double x = 10.0; x <= 50.0; x += 1.3)
        for (double t = 0.0; t < 2.0 * test::kPi; t += 0.05)
            for (double offset : {-1.0, 1.0}) {
                const double r = spec.r_outer + offset;
                Eigen::Vector3d p(x, r * std::cos(t), r * std::sin(t)), n;
                ASSERT_TRUE(field.Project(p, &n));
                worst = std::max(worst, std::abs(std::hypot(p.y(), p.z()) - spec.r_outer));
                worst_normal = std::max(worst_normal,
                                        (n - Eigen::Vector3d(0, std::cos(t), std::sin(t))).norm());
                ++count;
            }
    std::printf("noise-free cylinder: projection radial error max %.5f mm, normal error max %.5f\n",
                worst, worst_normal);
    EXPECT_GT(count, 0);
    EXPECT_LT(worst, 0.005);
    EXPECT_LT(worst_normal, 0.02);
}

TEST(RimlsField, ProjectReachesTheZeroSetOnNoisyData) {
    const test::PipeSpec spec = Cylinder(0.05);
    const RimlsField field(test::SamplePipe(spec).cloud);
    for (double t = 0.0; t < 2.0 * test::kPi; t += 0.1) {
        const double r = spec.r_outer + 1.0;
        Eigen::Vector3d p(30.0, r * std::cos(t), r * std::sin(t));
        ASSERT_TRUE(field.Project(p, nullptr));
        RimlsEvaluation e;
        ASSERT_TRUE(field.EvaluateDetailed(p, e));
        EXPECT_LE(std::abs(e.value), field.params().projection_threshold * e.local_h * 1.0001);
        EXPECT_LT(std::abs(std::hypot(p.y(), p.z()) - spec.r_outer), 0.08);
    }
}

TEST(RimlsField, UndefinedAwayFromTheData) {
    const RimlsField field(test::SamplePipe(Cylinder(0.05)).cloud);
    double f = 12.5;
    EXPECT_FALSE(field.Evaluate({30.0, 0.0, 0.0}, f, nullptr));  // on the axis
    EXPECT_FALSE(field.Evaluate({30.0, 275.0 + 2.0 * field.max_support_radius(), 0.0}, f, nullptr));
    EXPECT_FALSE(field.Evaluate({-10.0, 275.0, 0.0}, f, nullptr));  // beyond the pipe end
    EXPECT_FALSE(field.Evaluate({NAN, 275.0, 0.0}, f, nullptr));
    Eigen::Vector3d p(30.0, 200.0, 0.0);
    const Eigen::Vector3d before = p;
    EXPECT_FALSE(field.Project(p, nullptr));
    EXPECT_EQ(p, before);
}

TEST(RimlsField, DomainNeedsMinNeighbors) {
    const PointCloud plane = SamplePlane(20.0, 1.0, 0.0, 6);
    RimlsParams strict;
    strict.min_neighbors = 100;
    double f;
    EXPECT_TRUE(RimlsField(plane).Evaluate({10, 10, 0.2}, f, nullptr));
    EXPECT_FALSE(RimlsField(plane, strict).Evaluate({10, 10, 0.2}, f, nullptr));
}

TEST(RimlsField, SupportBallsCoverTheSamples) {
    const PointCloud plane = SamplePlane(20.0, 1.0, 0.0, 8);
    const RimlsField field(plane);
    std::vector<Eigen::Vector3f> centres;
    std::vector<float> radii;
    field.SupportBalls(centres, radii);
    ASSERT_EQ(centres.size(), plane.size());
    ASSERT_EQ(radii.size(), plane.size());
    auto key = [](const Eigen::Vector3f& p) { return std::make_tuple(p.x(), p.y(), p.z()); };
    std::vector<std::tuple<float, float, float>> a, b;
    for (const auto& p : plane.points) a.push_back(key(p));
    for (const auto& p : centres) b.push_back(key(p));
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    for (std::size_t i = 0; i < a.size(); ++i) {
        EXPECT_NEAR(std::get<0>(a[i]), std::get<0>(b[i]), 1e-5);
        EXPECT_NEAR(std::get<1>(a[i]), std::get<1>(b[i]), 1e-5);
    }
    for (float r : radii) {
        EXPECT_GT(r, 0.0f);
        EXPECT_LE(r, field.max_support_radius() * (1 + 1e-6));
    }
}

TEST(RimlsField, IdenticalAcrossThreadCounts) {
    const PointCloud cloud = test::SamplePipe(Cylinder(0.05)).cloud;
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        const RimlsField field(cloud);
        std::vector<double> values(20000, 0.0);
        tbb::parallel_for(std::size_t{0}, values.size(), [&](std::size_t i) {
            const double t = 0.000314 * double(i), r = 275.0 + 0.4 * std::sin(double(i));
            Eigen::Vector3d p(30.0 + 0.001 * double(i), r * std::cos(t), r * std::sin(t));
            double f = NAN;
            field.Evaluate(p, f, nullptr);
            if (field.Project(p, nullptr)) f += p.y() * 1e-3;
            values[i] = f;
        });
        return values;
    };
    const std::vector<double> one = run(1), two = run(2), four = run(4);
    for (std::size_t i = 0; i < one.size(); ++i) {
        ASSERT_EQ(std::memcmp(&one[i], &two[i], sizeof(double)), 0) << i;
        ASSERT_EQ(std::memcmp(&one[i], &four[i], sizeof(double)), 0) << i;
    }
}

TEST(RimlsField, RejectsBadParamsAndInput) {
    const PointCloud plane = SamplePlane(10.0, 1.0, 0.0, 9);
    RimlsParams p;
    p.filter_scale = 8.0;
    try {
        RimlsField f(plane, p);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("filter_scale"), std::string::npos);
    }
    p = {};
    p.sigma_n = 0.0;
    EXPECT_THROW(RimlsField(plane, p), ConfigError);
    PointCloud no_normals = plane;
    no_normals.normals.clear();
    EXPECT_THROW(RimlsField{no_normals}, InputError);
    PointCloud zero = plane;
    zero.normals[3].setZero();
    EXPECT_THROW(RimlsField{zero}, InputError);
}

}  // namespace
}  // namespace pipewall

namespace pipewall {
namespace {

TEST(RimlsField, FullChainOnPittedOvalPipe) {
    // Classification -> per-wall PCA normals -> RIMLS: probes 0.5 mm off the analytic surface on
    // both sides must get the right sign and about the right distance, pits included.
    test::PipeSpec spec;
    spec.length = 40.0;
    spec.noise = 0.05;
    spec.ovality = 0.01;
    spec.seed = 31;
    for (int k = 0; k < 8; ++k)
        spec.pits.push_back({k % 2 ? Wall::kInner : Wall::kOuter, 20.0, 0.8 * k, 8.0, 4.0});
    const test::SampledPipe pipe = test::SamplePipe(spec);
    const auto [inner, outer] = SplitByWall(pipe.cloud, ClassifyWallPoints(pipe.cloud));
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        PointCloud cloud = wall == Wall::kInner ? inner : outer;
        EstimateWallNormals(cloud, wall);
        const RimlsField field(cloud);
        std::size_t probes = 0, wrong_sign = 0, undefined = 0;
        double err_sum = 0.0, err_max = 0.0, pit_err_max = 0.0;
        for (double x = 5.0; x <= 35.0; x += 0.5)
            for (double t = 0.0; t < 2.0 * test::kPi; t += 0.004) {
                const double r = test::SurfaceRadius(spec, wall, x, t);
                const Eigen::Vector3d p(x, r * std::cos(t), r * std::sin(t));
                const Eigen::Vector3d n = test::SurfaceNormal(spec, wall, x, t);
                const bool in_pit =
                    std::abs(n.dot(Eigen::Vector3d(0, std::cos(t), std::sin(t)))) < 0.999;
                for (double d : {-0.5, 0.5}) {
                    double f;
                    ++probes;
                    if (!field.Evaluate(p + d * n, f, nullptr)) {
                        ++undefined;
                        continue;
                    }
                    wrong_sign += f * d <= 0.0;
                    const double e = std::abs(f - d);
                    err_sum += e, err_max = std::max(err_max, e);
                    if (in_pit) pit_err_max = std::max(pit_err_max, e);
                }
            }
        std::printf(
            "%s wall chain: %zu probes, %zu wrong sign, %zu undefined, |f - d| mean %.4f max %.4f "
            "(pits %.4f)\n",
            wall == Wall::kInner ? "inner" : "outer", probes, wrong_sign, undefined,
            err_sum / double(probes - undefined), err_max, pit_err_max);
        EXPECT_EQ(wrong_sign, 0u);
        EXPECT_EQ(undefined, 0u);
        EXPECT_LT(err_sum / double(probes - undefined), 0.03);
    }
}

}  // namespace
}  // namespace pipewall
