#include "pipewall/recon/normals.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>

#include "pipewall/error.h"
#include "pipewall/recon/rimls.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

test::PipeSpec NoisyPipe() {
    test::PipeSpec spec;
    spec.length = 40.0;
    spec.noise = 0.05;
    spec.seed = 11;
    return spec;
}

// Normals pointing the wrong way relative to the analytic ones, and the worst angle, degrees.
struct Agreement {
    std::size_t wrong = 0;
    std::size_t wrong_at_ends = 0;
    double max_angle_deg = 0.0;
};

Agreement Compare(const PointCloud& estimated, const PointCloud& truth, double length) {
    Agreement a;
    for (std::size_t i = 0; i < truth.size(); ++i) {
        const double c = estimated.normals[i].dot(truth.normals[i]);
        if (c <= 0.0) {
            ++a.wrong;
            const float x = truth.points[i].x();
            if (x < 2.0f || x > length - 2.0f) ++a.wrong_at_ends;
        }
        a.max_angle_deg =
            std::max(a.max_angle_deg, std::acos(std::min(1.0, std::abs(c))) * 180.0 / test::kPi);
    }
    return a;
}

TEST(EstimateWallNormals, OrientsBothWallsIncludingPipeEnds) {
    const test::PipeSpec spec = NoisyPipe();
    const test::SampledPipe pipe = test::SamplePipe(spec);
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        const PointCloud truth = test::TrueWall(pipe, wall);
        PointCloud cloud = truth;
        const NormalsReport report = EstimateWallNormals(cloud, wall);
        const Agreement a = Compare(cloud, truth, spec.length);
        std::printf("%s wall: %zu points, %zu flipped, %zu unsure, worst angle %.2f deg\n",
                    wall == Wall::kInner ? "inner" : "outer", report.points, report.flipped,
                    report.unsure, a.max_angle_deg);
        EXPECT_EQ(report.points, truth.size());
        EXPECT_EQ(a.wrong, 0u);
        EXPECT_EQ(report.unsure, 0u);
        EXPECT_LT(a.max_angle_deg, 15.0);  // one-sided neighbourhoods at the ends tilt the fit most
    }
}

TEST(EstimateWallNormals, ThinWallEndsStaySeparate) {
    // A 2 mm wall: a k-NN neighbourhood over both walls would mix them at this spacing, one wall at
    // a time it cannot.
    test::PipeSpec spec = NoisyPipe();
    spec.r_inner = spec.r_outer - 2.0;
    const test::SampledPipe pipe = test::SamplePipe(spec);
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        const PointCloud truth = test::TrueWall(pipe, wall);
        PointCloud cloud = truth;
        EstimateWallNormals(cloud, wall);
        const Agreement a = Compare(cloud, truth, spec.length);
        EXPECT_EQ(a.wrong, 0u);
        EXPECT_EQ(a.wrong_at_ends, 0u);
    }
}

TEST(OrientWallNormals, FixesRandomlyFlippedNormals) {
    const test::PipeSpec spec = NoisyPipe();
    const PointCloud truth = test::TrueWall(test::SamplePipe(spec), Wall::kOuter);
    PointCloud cloud = truth;
    std::mt19937 rng(3);
    std::bernoulli_distribution flip(0.05);
    std::size_t flipped = 0;
    for (auto& n : cloud.normals)
        if (flip(rng)) n = -n, ++flipped;
    ASSERT_GT(flipped, 1000u);

    // Flipped normals are what RIMLS cannot survive: count sign errors at +0.5 mm before and after.
    auto sign_errors = [&](const PointCloud& c) {
        const RimlsField field(c);
        std::size_t errors = 0;
        for (std::size_t i = 0; i < truth.size(); i += 7) {
            const Eigen::Vector3d p =
                truth.points[i].cast<double>() + 0.5 * truth.normals[i].cast<double>();
            double f;
            if (!field.Evaluate(p, f, nullptr) || f <= 0.0) ++errors;
        }
        return errors;
    };
    const std::size_t errors_before = sign_errors(cloud);

    const NormalsReport report = OrientWallNormals(cloud, Wall::kOuter);
    const std::size_t errors_after = sign_errors(cloud);
    std::printf("5%% flipped: %zu flipped in, %zu flipped back; RIMLS sign errors %zu -> %zu\n",
                flipped, report.flipped, errors_before, errors_after);
    EXPECT_EQ(report.flipped, flipped);
    EXPECT_EQ(report.unsure, 0u);
    EXPECT_EQ(Compare(cloud, truth, spec.length).wrong, 0u);
    EXPECT_GT(errors_before, 0u);
    EXPECT_EQ(errors_after, 0u);
}

TEST(OrientWallNormals, UnsureFlankNormalsFollowConfidentNeighbours) {
    // Steep pits on both walls; with a strict threshold their flank normals are "unsure" and their
    // signs are scrambled: the propagation over the k-NN graph must restore every one of them.
    test::PipeSpec spec = NoisyPipe();
    spec.noise = 0.0;
    spec.spacing = 0.5;
    spec.length = 30.0;
    for (int k = 0; k < 6; ++k)
        spec.pits.push_back({k % 2 ? Wall::kInner : Wall::kOuter, 15.0, 0.5 + k, 6.0, 4.0});
    const test::SampledPipe pipe = test::SamplePipe(spec);
    NormalParams params;
    params.unsure_threshold = 0.9;
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        const PointCloud truth = test::TrueWall(pipe, wall);
        PointCloud cloud = truth;
        std::mt19937 rng(5);
        std::bernoulli_distribution flip(0.5);
        for (auto& n : cloud.normals)
            if (flip(rng)) n = -n;
        const NormalsReport report = OrientWallNormals(cloud, wall, params);
        std::printf("pitted %s wall: %zu unsure, %zu propagated, %zu unresolved\n",
                    wall == Wall::kInner ? "inner" : "outer", report.unsure, report.propagated,
                    report.unresolved);
        EXPECT_GT(report.unsure, 100u);
        EXPECT_EQ(report.propagated, report.unsure);
        EXPECT_EQ(report.unresolved, 0u);
        EXPECT_EQ(Compare(cloud, truth, spec.length).wrong, 0u);
    }
}

TEST(EstimateWallNormals, RemovesLoneOffSurfacePointsButKeepsPits) {
    // Pits as steep as a pipe shows (bottom curvature radius ~8 mm: cos^2 profile, radius 10 mm,
    // depth 2 mm) on a noisy, unevenly sampled wall, plus lone points 1 mm off the surface on
    // both sides (the bore or outside, and inside the wall material where no radial gap shows
    // them): every outlier goes, every wall point stays.
    test::PipeSpec spec = NoisyPipe();
    spec.density_variation = 0.6;
    for (Wall wall : {Wall::kInner, Wall::kOuter})
        for (double theta : {0.5, 2.5, 4.5}) spec.pits.push_back({wall, 20.0, theta, 10.0, 2.0});
    const test::SampledPipe pipe = test::SamplePipe(spec);
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> ux(3.0, spec.length - 3.0), ut(0.0, 2.0 * test::kPi);
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        PointCloud cloud = test::TrueWall(pipe, wall);
        const std::size_t wall_points = cloud.size();
        for (int k = 0; k < 40; ++k) {
            const double x = ux(rng), t = ut(rng);
            const double off = k % 2 == 0 ? 1.0 : -1.0;  // along the normal out of the material
            const double r = test::SurfaceRadius(spec, wall, x, t);
            const Eigen::Vector3d on(x, r * std::cos(t), r * std::sin(t));
            const Eigen::Vector3d q = on + off * test::SurfaceNormal(spec, wall, x, t);
            cloud.points.push_back(q.cast<float>());
        }
        cloud.normals.clear();
        const NormalsReport report = EstimateWallNormals(cloud, wall);
        EXPECT_EQ(report.off_surface, 40u);
        ASSERT_EQ(cloud.size(), wall_points);
        ASSERT_EQ(cloud.normals.size(), wall_points);
        const PointCloud truth = test::TrueWall(pipe, wall);
        for (std::size_t i = 0; i < wall_points; ++i)
            ASSERT_EQ(cloud.points[i], truth.points[i]) << "wall point " << i << " removed";
    }
}

TEST(EstimateWallNormals, IdenticalAcrossThreadCounts) {
    const PointCloud truth = test::TrueWall(test::SamplePipe(NoisyPipe()), Wall::kInner);
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        PointCloud cloud = truth;
        EstimateWallNormals(cloud, Wall::kInner);
        return cloud.normals;
    };
    const auto one = run(1), two = run(2), four = run(4);
    ASSERT_EQ(one.size(), two.size());
    EXPECT_EQ(std::memcmp(one.data(), two.data(), one.size() * sizeof(one[0])), 0);
    EXPECT_EQ(std::memcmp(one.data(), four.data(), one.size() * sizeof(one[0])), 0);
}

TEST(EstimateWallNormals, RejectsBadInput) {
    PointCloud cloud = test::TrueWall(test::SamplePipe(NoisyPipe()), Wall::kOuter);
    try {
        EstimateWallNormals(cloud, Wall::kUnknown);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("wall"), std::string::npos);
    }
    NormalParams bad;
    bad.k = 2;
    EXPECT_THROW(EstimateWallNormals(cloud, Wall::kOuter, bad), ConfigError);
    bad = NormalParams{};
    bad.max_plane_distance = 0.0;
    EXPECT_THROW(EstimateWallNormals(cloud, Wall::kOuter, bad), ConfigError);
    PointCloud tiny;
    tiny.points.resize(2, Eigen::Vector3f(0, 1, 0));
    EXPECT_THROW(EstimateWallNormals(tiny, Wall::kOuter), InputError);
    cloud.normals.clear();
    EXPECT_THROW(OrientWallNormals(cloud, Wall::kOuter), InputError);
}

}  // namespace
}  // namespace pipewall
