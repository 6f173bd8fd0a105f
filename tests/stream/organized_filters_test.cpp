#include <gtest/gtest.h>

#include <cstdlib>
#include <iostream>
#include <limits>
#include <memory>
#include <random>

#include "pipewall/error.h"
#include "pipewall/filters/outlier_removal.h"
#include "pipewall/filters/pass_through.h"
#include "pipewall/filters/voxel_grid.h"
#include "pipewall/reference/pcl_frame_filters.h"
#include "pipewall/stream/organized_filters.h"
#include "pipewall/stream/synthetic_frame.h"
#include "stream_test_support.h"

namespace pipewall {
namespace {

// Loaded once: the frames are 640 × 480 and reading a PCD costs ~50 ms.
const Frame& RealPcdFrame() {
    static const Frame frame = ReadOrganizedPcd(test::KinectPcd());
    return frame;
}
const Frame& RealDepthFrame() {
    static const Frame frame = ReadFrame(test::KinectDepth());
    return frame;
}
const Frame& MilkFrame() {
    static const Frame frame = ReadOrganizedPcd(test::MilkPcd());
    return frame;
}
const Frame& SyntheticFrame() {
    static const Frame frame = MakeSyntheticFrame(SyntheticFrameParams{});
    return frame;
}

struct NamedFrame {
    const char* name;
    const Frame& (*get)();
};
const NamedFrame kFrames[] = {{"pcd", RealPcdFrame},
                              {"depth_tiff", RealDepthFrame},
                              {"milk_pcd", MilkFrame},
                              {"synthetic", SyntheticFrame}};

// The depth TIFF shows the PCD's scene: the slower outlier tests skip it.
const NamedFrame kOutlierFrames[] = {{"pcd", RealPcdFrame},
                                     {"milk_pcd", MilkFrame},
                                     {"synthetic", SyntheticFrame}};

class OrganizedFilterTest : public ::testing::TestWithParam<NamedFrame> {};
class OrganizedOutlierTest : public ::testing::TestWithParam<NamedFrame> {};

TEST_P(OrganizedFilterTest, PassThroughEqualsTheUnorganizedFilter) {
    const Frame& frame = GetParam().get();
    PassThroughParams params;
    params.field = PassThroughField::kZ;
    params.min = 800.0;
    params.max = 1200.0;
    const FrameFilterResult result = FilterFrame(frame, params);
    const FilterResult oracle = PassThrough(ToPointCloud(frame), params);
    EXPECT_EQ(test::KeptCompactIndices(frame, result.frame), oracle.kept_indices);
    EXPECT_EQ(result.points_out, oracle.points_out);
    EXPECT_TRUE(result.frame.organized);
    const FrameFilterResult pcl = FilterFrameWithPcl(frame, params);
    EXPECT_EQ(test::KeptCompactIndices(frame, pcl.frame), oracle.kept_indices);
}

TEST_P(OrganizedFilterTest, VoxelGridEqualsTheUnorganizedFilterAndPcl) {
    const Frame& frame = GetParam().get();
    const VoxelGridParams params{20.0};
    const FrameFilterResult result = FilterFrame(frame, params);
    const FilterResult oracle = VoxelDownsample(ToPointCloud(frame), params);
    ASSERT_EQ(result.frame.points.size(), oracle.cloud.size());
    EXPECT_FALSE(result.frame.organized);
    const FrameFilterResult pcl = FilterFrameWithPcl(frame, params);
    ASSERT_EQ(pcl.frame.points.size(), oracle.cloud.size());
    for (std::size_t i = 0; i < oracle.cloud.size(); ++i) {
        ASSERT_EQ(result.frame.points[i], oracle.cloud.points[i]);
        // PCL sums centroids in float.
        ASSERT_LT((pcl.frame.points[i] - oracle.cloud.points[i]).norm(), 0.01f) << i;
    }
}

TEST_P(OrganizedFilterTest, VoxelGridEqualsTheUnorganizedFilterOverTheSweepsLeaves) {
    // The frame filter's own radix sort against VoxelDownsample, leaves from a fine grid (many
    // key digits) to one that holds the frame in a few voxels.
    const Frame& frame = GetParam().get();
    for (double leaf : {1.0, 5.0, 50.0, 500.0, 5000.0}) {
        const FrameFilterResult result = FilterFrame(frame, VoxelGridParams{leaf});
        const FilterResult oracle = VoxelDownsample(ToPointCloud(frame), VoxelGridParams{leaf});
        ASSERT_EQ(result.frame.points.size(), oracle.cloud.size()) << "leaf " << leaf;
        EXPECT_EQ(result.points_out, oracle.cloud.size());
        for (std::size_t i = 0; i < oracle.cloud.size(); ++i) {
            ASSERT_EQ(result.frame.points[i], oracle.cloud.points[i]) << "leaf " << leaf << ", " << i;
        }
    }
}

TEST_P(OrganizedOutlierTest, StatisticalOutlierRemovalEqualsTheUnorganizedFilter) {
    const Frame& frame = GetParam().get();
    const PointCloud cloud = ToPointCloud(frame);
    for (double multiplier : {0.1, 3.0}) {
        StatisticalOutlierParams params;
        params.mean_k = 10;  // the paper's K
        params.multiplier = multiplier;
        const FrameFilterResult result = FilterFrame(frame, params);
        const FilterResult oracle = RemoveStatisticalOutliers(cloud, params);
        EXPECT_EQ(test::KeptCompactIndices(frame, result.frame), oracle.kept_indices)
            << "m = " << multiplier;
        EXPECT_LT(result.tree_fallbacks, result.points_in / 100);
    }
}

TEST_P(OrganizedOutlierTest, RadiusOutlierRemovalEqualsTheUnorganizedFilter) {
    const Frame& frame = GetParam().get();
    const PointCloud cloud = ToPointCloud(frame);
    // The paper's K = 25 at r = 50 mm, a small radius that removes a lot, and r = 100 mm, whose
    // window exceeds the cap near the camera so the k-d tree fallback runs.
    const std::pair<double, int> cases[] = {{50.0, 25}, {5.0, 10}, {100.0, 25}};
    for (const auto& [radius, k] : cases) {
        RadiusOutlierParams params;
        params.radius = radius;
        params.min_neighbors = k;
        const FrameFilterResult result = FilterFrame(frame, params);
        const FilterResult oracle = RemoveRadiusOutliers(cloud, params);
        EXPECT_EQ(test::KeptCompactIndices(frame, result.frame), oracle.kept_indices)
            << "r = " << radius << ", K = " << k;
    }
}

TEST_P(OrganizedOutlierTest, WindowedStatisticalOutlierRemovalAgreesWithTheExactFilter) {
    // The documented approximation against the exact filter (itself tested against the
    // unorganized oracle above): the share of identical keep/remove decisions.
    const Frame& frame = GetParam().get();
    for (double multiplier : {1.0, 3.0}) {
        StatisticalOutlierParams sor;
        sor.mean_k = 10;
        sor.multiplier = multiplier;
        const FrameFilterResult exact = FilterFrame(frame, sor);
        for (int half_window : {3, 4}) {
            WindowedOutlierParams windowed;
            windowed.sor = sor;
            windowed.half_window = half_window;
            const FrameFilterResult approximate = FilterFrame(frame, windowed);
            std::size_t same = 0;
            for (std::size_t i = 0; i < frame.points.size(); ++i) {
                if (!frame.points[i].allFinite()) continue;
                same += approximate.frame.points[i].allFinite() ==
                        exact.frame.points[i].allFinite();
            }
            const double agreement = double(same) / double(exact.points_in);
            std::cout << GetParam().name << ", m = " << multiplier << ", w = " << half_window
                      << ": " << agreement * 100.0 << " % identical decisions, "
                      << approximate.points_out << " vs " << exact.points_out << " kept\n";
            EXPECT_GE(agreement, 0.995) << "m = " << multiplier << ", w = " << half_window;
            EXPECT_EQ(approximate.points_in, exact.points_in);
        }
    }
}

TEST(OrganizedFilter, WindowedStatisticalOutlierRemovalIsExactWhereItHasNoWindow) {
    // PCL has no window and an unorganized frame no pixels: both run the exact SOR.
    const Frame& frame = RealPcdFrame();
    WindowedOutlierParams windowed;
    windowed.sor.mean_k = 10;
    windowed.sor.multiplier = 1.0;
    EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrameWithPcl(frame, windowed).frame),
              test::KeptCompactIndices(frame, FilterFrameWithPcl(frame, windowed.sor).frame));
    const Frame voxels = FilterFrame(SyntheticFrame(), VoxelGridParams{10.0}).frame;
    EXPECT_EQ(FilterFrame(voxels, windowed).points_out,
              RemoveStatisticalOutliers(ToPointCloud(voxels), windowed.sor).points_out);
}

TEST(OrganizedFilter, StatisticalOutlierRemovalStaysExactAmongManyFloatingPoints) {
    // Ten times the synthetic outliers (random depths from 0.4 m): points floating in front of
    // the scene, settled through the tiles best first.
    SyntheticFrameParams scene;
    scene.outlier_fraction = 0.02;
    scene.seed = 3;
    const Frame frame = MakeSyntheticFrame(scene);
    StatisticalOutlierParams sor;
    sor.mean_k = 10;
    sor.multiplier = 1.0;
    const FrameFilterResult result = FilterFrame(frame, sor);
    EXPECT_GT(result.tree_fallbacks, std::size_t(3000));
    EXPECT_EQ(test::KeptCompactIndices(frame, result.frame),
              RemoveStatisticalOutliers(ToPointCloud(frame), sor).kept_indices);
}

TEST(OrganizedFilter, ASelectionMadeElsewhereKeepsItsPointsInTheirPixels) {
    Frame frame;
    frame.width = 3;
    frame.height = 2;
    frame.organized = true;
    const float nan = std::numeric_limits<float>::quiet_NaN();
    frame.points = {{1, 1, 1}, {nan, nan, nan}, {2, 2, 2}, {3, 3, 3}, {nan, nan, nan}, {4, 4, 4}};
    // ToPointCloud(frame) holds pixels 0, 2, 3, 5; keep its points 1 and 3 (pixels 2 and 5).
    const FrameFilterResult kept = KeepFrameSelection(frame, {3, 1});
    EXPECT_EQ(kept.points_in, 4u);
    EXPECT_EQ(kept.points_out, 2u);
    ASSERT_TRUE(kept.frame.organized);
    ASSERT_EQ(kept.frame.points.size(), 6u);
    for (const std::size_t pixel : {0, 1, 3, 4}) EXPECT_FALSE(kept.frame.points[pixel].allFinite());
    EXPECT_EQ(kept.frame.points[2], frame.points[2]);
    EXPECT_EQ(kept.frame.points[5], frame.points[5]);
    EXPECT_THROW(KeepFrameSelection(frame, {4}), InputError);

    const FrameFilterResult replaced = ReplaceFramePoints(frame, {{5, 5, 5}});
    EXPECT_FALSE(replaced.frame.organized);
    EXPECT_EQ(replaced.points_in, 4u);
    EXPECT_EQ(replaced.points_out, 1u);
    Frame empty = frame;
    for (auto& p : empty.points) p = Eigen::Vector3f::Constant(nan);
    EXPECT_THROW(KeepFrameSelection(empty, {}), InputError);
    EXPECT_THROW(FilterFrameWithPcl(empty, VoxelGridParams{10.0}), InputError);
}

TEST(OrganizedFilter, PclImplementationAgreesOnOutlierFilters) {
    const Frame& frame = RealPcdFrame();
    StatisticalOutlierParams sor;
    sor.mean_k = 10;
    sor.multiplier = 1.0;
    EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, sor).frame),
              test::KeptCompactIndices(frame, FilterFrameWithPcl(frame, sor).frame));
    RadiusOutlierParams ror;
    ror.radius = 20.0;
    ror.min_neighbors = 25;
    EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, ror).frame),
              test::KeptCompactIndices(frame, FilterFrameWithPcl(frame, ror).frame));
}

INSTANTIATE_TEST_SUITE_P(Frames, OrganizedFilterTest, ::testing::ValuesIn(kFrames),
                         [](const auto& info) { return std::string(info.param.name); });
INSTANTIATE_TEST_SUITE_P(Frames, OrganizedOutlierTest, ::testing::ValuesIn(kOutlierFrames),
                         [](const auto& info) { return std::string(info.param.name); });

// Forces the SSE2 kernels (the ones a CPU without AVX2 runs) while in scope.
struct ScopedNoAvx2 {
    ScopedNoAvx2() { setenv("PIPEWALL_DISABLE_AVX2", "1", 1); }
    ~ScopedNoAvx2() { unsetenv("PIPEWALL_DISABLE_AVX2"); }
};

// A 200 × 150 corner of the synthetic scene: small enough for many oracle runs.
Frame SyntheticCorner() {
    SyntheticFrameParams scene;
    scene.width = 200;
    scene.height = 150;
    scene.seed = 5;
    return MakeSyntheticFrame(scene);
}

TEST(OrganizedFilter, StatisticalOutlierRemovalIsExactForEveryNeighbourCountOnBothKernels) {
    // Slot counts of the eight-pixel search across its range (K = 1 .. 15, the bitonic merger
    // with more and less padding) and the one-pixel-at-a-time path beyond it (K = 16, 20),
    // through the AVX2 kernels (when the CPU has AVX2) and through the SSE2 ones that
    // PIPEWALL_DISABLE_AVX2 forces.
    const Frame frame = SyntheticCorner();
    const PointCloud cloud = ToPointCloud(frame);
    for (int k : {1, 2, 5, 7, 8, 9, 12, 15, 16, 20}) {
        StatisticalOutlierParams sor;
        sor.mean_k = k;
        sor.multiplier = 1.0;
        const std::vector<std::uint32_t> oracle =
            RemoveStatisticalOutliers(cloud, sor).kept_indices;
        EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, sor).frame), oracle)
            << "K = " << k;
        const ScopedNoAvx2 sse2;
        EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, sor).frame), oracle)
            << "K = " << k << ", SSE2";
    }
}

TEST(OrganizedFilter, RadiusOutlierRemovalIsExactForLargeNeighbourCountsOnBothKernels) {
    // The sweep's large K (the first block cannot settle them, whole windows are counted, the
    // r = 100 mm window exceeds the cap near the camera), on both kernels.
    const Frame frame = SyntheticCorner();
    const PointCloud cloud = ToPointCloud(frame);
    const std::pair<double, int> cases[] = {{50.0, 60}, {50.0, 200}, {100.0, 200}, {5.0, 1}};
    for (const auto& [radius, k] : cases) {
        RadiusOutlierParams params;
        params.radius = radius;
        params.min_neighbors = k;
        const std::vector<std::uint32_t> oracle =
            RemoveRadiusOutliers(cloud, params).kept_indices;
        EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, params).frame), oracle)
            << "r = " << radius << ", K = " << k;
        const ScopedNoAvx2 sse2;
        EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, params).frame), oracle)
            << "r = " << radius << ", K = " << k << ", SSE2";
    }
}

TEST(OrganizedFilter, ShiftedPointsStayExactThroughTheDeviationMargin) {
    // Points off their pixel rays by up to ~1.5 px: the window grows by twice the deviation.
    Frame frame = SyntheticFrame();
    std::mt19937 random(7);
    std::uniform_real_distribution<float> shift(-3.0f, 3.0f);
    for (auto& p : frame.points) {
        if (p.allFinite()) p.x() += shift(random);
    }
    EXPECT_GT(MaxPixelDeviation(frame), 0.5);
    StatisticalOutlierParams sor;
    sor.mean_k = 10;
    sor.multiplier = 0.5;
    EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, sor).frame),
              RemoveStatisticalOutliers(ToPointCloud(frame), sor).kept_indices);
    RadiusOutlierParams ror;
    ror.radius = 8.0;
    ror.min_neighbors = 20;
    EXPECT_EQ(test::KeptCompactIndices(frame, FilterFrame(frame, ror).frame),
              RemoveRadiusOutliers(ToPointCloud(frame), ror).kept_indices);
}

TEST(OrganizedFilter, UnorganizedInputUsesTheTree) {
    const Frame voxels = FilterFrame(SyntheticFrame(), VoxelGridParams{10.0}).frame;
    StatisticalOutlierParams sor;
    sor.mean_k = 10;
    const FrameFilterResult result = FilterFrame(voxels, sor);
    EXPECT_EQ(result.points_out,
              RemoveStatisticalOutliers(ToPointCloud(voxels), sor).points_out);
}

TEST(OrganizedFilter, InvalidParamsAndSpecs) {
    StatisticalOutlierParams sor;  // mean_k 0 = auto is not allowed on frames
    EXPECT_THROW(FilterFrame(SyntheticFrame(), sor), ConfigError);
    RadiusOutlierParams ror;
    EXPECT_THROW(FilterFrame(SyntheticFrame(), ror), ConfigError);
    Frame empty = SyntheticFrame();
    for (auto& p : empty.points) p = Eigen::Vector3f::Constant(std::nanf(""));
    EXPECT_THROW(FilterFrame(empty, PassThroughParams{}), InputError);
    EXPECT_EQ(FrameFilterName(ParseFrameFilter("sor:10:1.5")), "sor");
    EXPECT_EQ(std::get<RadiusOutlierParams>(ParseFrameFilter("ror:50:25")).min_neighbors, 25);
    EXPECT_EQ(std::get<PassThroughParams>(ParseFrameFilter("passthrough:z:0:3000")).max, 3000.0);
    EXPECT_THROW(ParseFrameFilter("ror:50"), ConfigError);
    EXPECT_EQ(FrameFilterName(ParseFrameFilter("sorwindow:10:1")), "sorwindow");
    EXPECT_EQ(std::get<WindowedOutlierParams>(ParseFrameFilter("sorwindow:10:1")).half_window, 3);
    const auto windowed = std::get<WindowedOutlierParams>(ParseFrameFilter("sorwindow:12:2.5:6"));
    EXPECT_EQ(windowed.sor.mean_k, 12);
    EXPECT_EQ(windowed.sor.multiplier, 2.5);
    EXPECT_EQ(windowed.half_window, 6);
    EXPECT_THROW(ParseFrameFilter("sorwindow:10:1:0"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("sorwindow:10:1:17"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("sorwindow:0:1"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("sorwindow:10"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("median:3"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("voxelgrid:abc"), ConfigError);
    EXPECT_THROW(ParseFrameFilter("voxelgrid:-1"), ConfigError);
}

}  // namespace
}  // namespace pipewall
