#include "pipewall/filters/point_resolution.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "filter_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

PointCloud Grid(float dx, float dy, int nx, int ny) {
    PointCloud cloud;
    for (int i = 0; i < nx; ++i) {
        for (int j = 0; j < ny; ++j) cloud.points.emplace_back(i * dx, j * dy, 0.0f);
    }
    return cloud;
}

TEST(EstimatePointResolution, EqualsGridSpacing) {
    const PointCloud grid = Grid(0.8f, 0.5f, 200, 200);
    EXPECT_NEAR(EstimatePointResolution(grid), 0.5, 1e-5);
    // Paper variant: the 3D nearest neighbour is the y neighbour, so the x gap is 0.
    PointResolutionParams x_only;
    x_only.axis_only_x = true;
    EXPECT_NEAR(EstimatePointResolution(grid, x_only), 0.0, 1e-6);
    const PointCloud x_grid = Grid(0.5f, 0.8f, 200, 200);
    EXPECT_NEAR(EstimatePointResolution(x_grid, x_only), 0.5, 1e-5);
}

TEST(EstimatePointResolution, FullSampleEqualsBruteForce) {
    std::mt19937 rng(3);
    std::uniform_real_distribution<float> u(0.0f, 50.0f);
    PointCloud cloud;
    for (int i = 0; i < 3000; ++i) cloud.points.emplace_back(u(rng), u(rng), u(rng));
    double sum = 0.0, sum_x = 0.0;
    for (std::size_t i = 0; i < cloud.size(); ++i) {
        double best = std::numeric_limits<double>::infinity();
        std::size_t best_j = 0;
        for (std::size_t j = 0; j < cloud.size(); ++j) {
            const double d = (cloud.points[i] - cloud.points[j]).cast<double>().squaredNorm();
            if (j != i && d < best) best = d, best_j = j;
        }
        sum += std::sqrt(best);
        sum_x += std::abs(double(cloud.points[i].x()) - cloud.points[best_j].x());
    }
    PointResolutionParams params;
    params.sample_fraction = 1.0;
    EXPECT_NEAR(EstimatePointResolution(cloud, params), sum / 3000.0, 1e-6 * sum / 3000.0);
    params.axis_only_x = true;
    EXPECT_NEAR(EstimatePointResolution(cloud, params), sum_x / 3000.0, 1e-6 * sum_x / 3000.0);
}

TEST(EstimatePointResolution, SampleIsRepresentativeAndSeeded) {
    const PointCloud pipe = test::MakeNoisyPipe(200000, 13);
    PointResolutionParams full;
    full.sample_fraction = 1.0;
    const double all = EstimatePointResolution(pipe, full);
    PointResolutionParams five;  // 5 %
    const double sampled = EstimatePointResolution(pipe, five);
    EXPECT_NEAR(sampled, all, 0.03 * all);
    EXPECT_EQ(sampled, EstimatePointResolution(pipe, five));
    // Poisson-random surface of 0.29 points/mm²: mean NN distance 0.5 / sqrt(density) = 0.93 mm
    // on the surface; the 0.2 mm radial noise adds a little.
    EXPECT_GT(all, 0.93);
    EXPECT_LT(all, 1.1);
    PointResolutionParams x_only = five;
    x_only.axis_only_x = true;
    EXPECT_LT(EstimatePointResolution(pipe, x_only), sampled);
}

TEST(EstimatePointResolution, RejectsBadParamsAndInput) {
    PointResolutionParams params;
    params.sample_fraction = 0.0;
    try {
        params.Validate();
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "point_resolution: sample_fraction must be in (0, 1], got 0");
    }
    PointCloud one;
    one.points = {{1, 2, 3}};
    EXPECT_THROW(EstimatePointResolution(one), InputError);
    EXPECT_THROW(EstimatePointResolution(PointCloud{}), InputError);
}

}  // namespace
}  // namespace pipewall
