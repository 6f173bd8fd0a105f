#include "pipewall/recon/wall_points.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cstdio>
#include <random>
#include <string>

#include "pipewall/error.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

// Oval (+-2.75 mm) pipe, 4 mm pits on both walls (some facing each other, leaving 4 mm of wall),
// density varying 1:3 around the circumference, a hole in the outer wall and far outliers.
test::PipeSpec HardPipe() {
    test::PipeSpec spec;
    spec.length = 120.0;
    spec.noise = 0.05;
    spec.ovality = 0.01;
    spec.density_variation = 0.5;
    spec.outlier_fraction = 0.002;
    spec.hole_theta_lo = 1.0, spec.hole_theta_hi = 1.6, spec.hole_x_lo = 30.0,
    spec.hole_x_hi = 90.0;
    spec.seed = 21;
    for (int k = 0; k < 12; ++k) {
        const double x = 8.0 + 9.5 * k, theta = 0.5 * k;
        spec.pits.push_back({Wall::kOuter, x, theta, 8.0, 4.0});
        spec.pits.push_back({Wall::kInner, x, theta + (k % 3 == 0 ? 0.0 : 0.2), 8.0, 4.0});
    }
    spec.pits.push_back({Wall::kInner, 60.0, 1.3, 10.0, 4.0});  // inside the outer-wall hole
    return spec;
}

struct Score {
    std::size_t wall_points = 0, wall_correct = 0, outliers = 0, outliers_unknown = 0;
};

Score ScoreLabels(const test::SampledPipe& pipe, const WallLabels& labels) {
    Score s;
    for (std::size_t i = 0; i < pipe.truth.size(); ++i) {
        if (pipe.truth[i] == Wall::kUnknown) {
            ++s.outliers;
            s.outliers_unknown += labels.labels[i] == Wall::kUnknown;
        } else {
            ++s.wall_points;
            s.wall_correct += labels.labels[i] == pipe.truth[i];
        }
    }
    return s;
}

TEST(ClassifyWallPoints, OvalPittedPipeWithHoleAndOutliers) {
    const test::SampledPipe pipe = test::SamplePipe(HardPipe());
    const WallLabels labels = ClassifyWallPoints(pipe.cloud);
    const Score s = ScoreLabels(pipe, labels);
    const double accuracy = double(s.wall_correct) / double(s.wall_points);
    std::printf(
        "walls: %zu/%zu correct (%.5f), outliers %zu/%zu unknown, %zu of %zu bins borrowed\n",
        s.wall_correct, s.wall_points, accuracy, s.outliers_unknown, s.outliers,
        labels.borrowed_split_bins, labels.occupied_bins);
    ASSERT_EQ(labels.labels.size(), pipe.cloud.size());
    EXPECT_GT(accuracy, 0.999);
    EXPECT_GT(s.outliers, 100u);
    EXPECT_EQ(s.outliers_unknown, s.outliers);
    EXPECT_EQ(labels.inner_count + labels.outer_count + labels.unknown_count, pipe.cloud.size());
    EXPECT_GT(labels.borrowed_split_bins, 0u);  // the hole's bins have one wall only
}

// Dense blobs hovering 3.5 mm off a wall (debris, a fixture), with HardPipe's far outliers
// around, touch no wall point but are closer than outlier_distance; the pits of HardPipe around
// them must keep every point.
TEST(ClassifyWallPoints, ClustersJustOffAWallAreOutliersAndPitsAreNot) {
    test::SampledPipe pipe = test::SamplePipe(HardPipe());
    std::mt19937 rng(4);
    std::normal_distribution<double> spread(0.0, 0.3);
    const auto add_cluster = [&](double x, double theta, double r) {
        for (int k = 0; k < 40; ++k) {
            const double t = theta + spread(rng) / r, rr = r + spread(rng);
            pipe.cloud.points.emplace_back(float(x + spread(rng)), float(rr * std::cos(t)),
                                           float(rr * std::sin(t)));
            pipe.truth.push_back(Wall::kUnknown);
        }
    };
    add_cluster(45.0, 2.9, 263.0 - 3.5);  // in the bore
    add_cluster(75.0, 4.4, 275.0 + 3.5);  // just outside the pipe
    const WallLabels labels = ClassifyWallPoints(pipe.cloud);
    const Score s = ScoreLabels(pipe, labels);
    EXPECT_EQ(s.outliers_unknown, s.outliers);
    EXPECT_GT(double(s.wall_correct) / double(s.wall_points), 0.999);
}

// Debris clusters larger than the wall's share of their bins (1,500 points against ~180 of the
// wall in a 20 mm x 2° bin), 3-19 mm off it beyond an empty gap: cut whole, and no wall point goes
// with them. (A cluster whose tail fills the gap is the sheet filter's.)
TEST(ClassifyWallPoints, ClustersOutnumberingTheWallInTheirBinAreCutWithoutTheWall) {
    test::SampledPipe pipe = test::SamplePipe(HardPipe());
    std::mt19937 rng(9);
    std::normal_distribution<double> spread(0.0, 0.3);
    const auto add_cluster = [&](double x, double theta, double r) {
        for (int k = 0; k < 1500; ++k) {
            const double t = theta + spread(rng) / r, rr = r + spread(rng);
            pipe.cloud.points.emplace_back(float(x + spread(rng)), float(rr * std::cos(t)),
                                           float(rr * std::sin(t)));
            pipe.truth.push_back(Wall::kUnknown);
        }
    };
    add_cluster(8.0, 1.2, 263.0 - 19.0);    // deep in the bore near an end
    add_cluster(115.0, 4.1, 263.0 - 3.4);  // just inside the inner wall, near the far end
    add_cluster(100.0, 5.5, 275.0 + 4.0);  // just outside the pipe
    const WallLabels labels = ClassifyWallPoints(pipe.cloud);
    const Score s = ScoreLabels(pipe, labels);
    EXPECT_EQ(s.outliers_unknown, s.outliers);
    EXPECT_GT(double(s.wall_correct) / double(s.wall_points), 0.999);
}

TEST(ClassifyWallPoints, OvalityOfThreePercentAndShortPipe) {
    test::PipeSpec spec;
    spec.length = 25.0;  // two axial bins: both are pipe ends
    spec.noise = 0.1;
    spec.ovality = 0.03;  // +-8 mm, well beyond the wall thickness around the circumference
    spec.seed = 22;
    const test::SampledPipe pipe = test::SamplePipe(spec);
    const Score s = ScoreLabels(pipe, ClassifyWallPoints(pipe.cloud));
    EXPECT_EQ(s.wall_correct, s.wall_points);
}

// Pits deeper than half the wall (60 % wall loss, as on the held-out synth pipe of issue 12) reach
// past the neighbourhood's split radius, with their flanks filling every radius between the wall
// and the pit bottom: the bin's split is its gap to the other wall, not the neighbours' radius
// (which had handed the pit bottoms to the other wall, a 2.7 mm error in the map).
TEST(ClassifyWallPoints, PitsDeeperThanHalfTheWallStayOnTheirWall) {
    test::PipeSpec spec;
    spec.r_inner = 44.0;
    spec.r_outer = 50.0;
    spec.length = 150.0;
    spec.spacing = 0.5;
    spec.noise = 0.05;
    spec.ovality = 0.002;
    spec.seed = 31;
    spec.pits.push_back({Wall::kInner, 87.7, 0.16, 13.1, 3.56});
    spec.pits.push_back({Wall::kOuter, 30.0, 3.0, 12.0, 3.6});
    spec.pits.push_back({Wall::kInner, 120.0, 5.0, 9.0, 3.4});
    const test::SampledPipe pipe = test::SamplePipe(spec);
    const WallLabels labels = ClassifyWallPoints(pipe.cloud);
    const Score s = ScoreLabels(pipe, labels);
    EXPECT_EQ(s.wall_correct, s.wall_points);
}

TEST(SplitByWall, KeepsPointsAndNormalsOfEachWall) {
    test::PipeSpec spec;
    spec.length = 30.0;
    spec.outlier_fraction = 0.01;
    spec.seed = 23;
    const test::SampledPipe pipe = test::SamplePipe(spec);
    const WallLabels labels = ClassifyWallPoints(pipe.cloud);
    const auto [inner, outer] = SplitByWall(pipe.cloud, labels);
    EXPECT_EQ(inner.size(), labels.inner_count);
    EXPECT_EQ(outer.size(), labels.outer_count);
    ASSERT_TRUE(inner.has_normals());
    ASSERT_TRUE(outer.has_normals());
    for (const auto& p : inner.points) EXPECT_NEAR(std::hypot(p.y(), p.z()), spec.r_inner, 0.01);
    for (const auto& p : outer.points) EXPECT_NEAR(std::hypot(p.y(), p.z()), spec.r_outer, 0.01);
    WallLabels short_labels = labels;
    short_labels.labels.pop_back();
    EXPECT_THROW(SplitByWall(pipe.cloud, short_labels), InputError);
}

TEST(ClassifyWallPoints, IdenticalAcrossThreadCounts) {
    test::PipeSpec spec = HardPipe();
    spec.length = 40.0;
    const test::SampledPipe pipe = test::SamplePipe(spec);
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
        return ClassifyWallPoints(pipe.cloud).labels;
    };
    const auto one = run(1);
    EXPECT_EQ(one, run(2));
    EXPECT_EQ(one, run(4));
}

TEST(ClassifyWallPoints, RejectsBadInput) {
    EXPECT_THROW(ClassifyWallPoints(PointCloud{}), InputError);
    test::PipeSpec spec;
    spec.length = 20.0;
    spec.inner = false;  // one wall only: there is no split to find
    EXPECT_THROW(ClassifyWallPoints(test::SamplePipe(spec).cloud), InputError);
    WallClassifyParams bad;
    bad.bin_angle_deg = 0.0;
    try {
        ClassifyWallPoints(test::SamplePipe(spec).cloud, bad);
        FAIL() << "no throw";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("bin_angle_deg"), std::string::npos);
    }
}

}  // namespace
}  // namespace pipewall
