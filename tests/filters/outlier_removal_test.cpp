#include "pipewall/filters/outlier_removal.h"

#include <gtest/gtest.h>
#include <pcl/filters/radius_outlier_removal.h>
#include <pcl/filters/statistical_outlier_removal.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <iterator>

#include "filter_test_support.h"
#include "pipewall/error.h"
#include "pipewall/filters/point_resolution.h"
#include "pipewall/filters/voxel_grid.h"

namespace pipewall {
namespace {

std::vector<std::uint32_t> PclRor(const PointCloud& cloud, double radius, int min_neighbors) {
    pcl::RadiusOutlierRemoval<pcl::PointXYZ> ror;
    ror.setInputCloud(test::ToPcl(cloud));
    ror.setRadiusSearch(radius);
    ror.setMinNeighborsInRadius(min_neighbors);
    pcl::Indices kept;
    ror.filter(kept);
    return test::ToU32(kept);
}

std::vector<std::uint32_t> PclSor(const PointCloud& cloud, int mean_k, double multiplier) {
    pcl::StatisticalOutlierRemoval<pcl::PointXYZ> sor;
    sor.setInputCloud(test::ToPcl(cloud));
    sor.setMeanK(mean_k);
    sor.setStddevMulThresh(multiplier);
    pcl::Indices kept;
    sor.filter(kept);
    return test::ToU32(kept);
}

std::vector<std::uint32_t> SymmetricDifference(const std::vector<std::uint32_t>& a,
                                               const std::vector<std::uint32_t>& b) {
    std::vector<std::uint32_t> diff;
    std::set_symmetric_difference(a.begin(), a.end(), b.begin(), b.end(), std::back_inserter(diff));
    return diff;
}

// Kept indices equal PCL's; any disagreement must sit on the threshold. PCL's own k-d tree
// recomputes the score of the disputed points independently.
void ExpectSorMatchesPcl(const PointCloud& cloud, int mean_k, double multiplier) {
    StatisticalOutlierParams params;
    params.mean_k = mean_k;
    params.multiplier = multiplier;
    const FilterResult ours = RemoveStatisticalOutliers(cloud, params);
    const auto expected = PclSor(cloud, mean_k, multiplier);
    const auto diff = SymmetricDifference(ours.kept_indices, expected);
    EXPECT_LT(expected.size(), cloud.size()) << "the case must remove something";
    EXPECT_EQ(diff.size(), 0u) << "points classified differently from PCL";
    if (!diff.empty()) {
        pcl::KdTreeFLANN<pcl::PointXYZ> tree;
        const auto pcl_cloud = test::ToPcl(cloud);
        tree.setInputCloud(pcl_cloud);
        std::vector<float> scores(cloud.size());
        pcl::Indices idx;
        std::vector<float> d2;
        double sum = 0, sq = 0;
        for (std::size_t i = 0; i < cloud.size(); ++i) {
            tree.nearestKSearch((*pcl_cloud)[i], mean_k + 1, idx, d2);
            double s = 0;
            for (int k = 1; k <= mean_k; ++k) s += std::sqrt(double(d2[k]));
            scores[i] = float(s / mean_k);
            sum += scores[i];
            sq += double(scores[i]) * scores[i];
        }
        const double n = double(cloud.size());
        const double threshold =
            sum / n + multiplier * std::sqrt((sq - sum * sum / n) / (n - 1));
        for (std::uint32_t i : diff) {
            EXPECT_LE(std::abs(scores[i] - threshold), 1e-5 * threshold) << "point " << i;
        }
    }
    EXPECT_EQ(ours.points_out, ours.kept_indices.size());
    ASSERT_EQ(ours.cloud.size(), ours.kept_indices.size());
    for (std::size_t i = 0; i < ours.kept_indices.size(); i += 997) {
        EXPECT_EQ(ours.cloud.points[i], cloud.points[ours.kept_indices[i]]);
    }
}

void ExpectRorMatchesPcl(const PointCloud& cloud, double radius, int min_neighbors) {
    RadiusOutlierParams params;
    params.radius = radius;
    params.min_neighbors = min_neighbors;
    const FilterResult ours = RemoveRadiusOutliers(cloud, params);
    const auto expected = PclRor(cloud, radius, min_neighbors);
    EXPECT_LT(expected.size(), cloud.size()) << "the case must remove something";
    EXPECT_EQ(ours.kept_indices, expected);
    EXPECT_EQ(ours.points_out, expected.size());
}

class OutlierRemovalOnRealData : public ::testing::Test {
   protected:
    static void SetUpTestSuite() {
        // Kinect frame in mm: depth quantised to whole mm, so many exactly tied distances. Every
        // fourth point (about 68,000) keeps PCL's single-threaded oracle quick.
        kinect_ = new PointCloud(test::LoadRealCloud(
            "pcl-kinect-frames/frame_20121214T142256.068683.pcd", 1000.0f, 4));
        mug_ = new PointCloud(test::LoadRealCloud("gpd-table-mug/table_mug.pcd", 1000.0f, 2));
    }
    static void TearDownTestSuite() {
        delete kinect_;
        delete mug_;
    }
    static PointCloud* kinect_;
    static PointCloud* mug_;
};
PointCloud* OutlierRemovalOnRealData::kinect_ = nullptr;
PointCloud* OutlierRemovalOnRealData::mug_ = nullptr;

TEST_F(OutlierRemovalOnRealData, RadiusMatchesPclOnKinectFrame) {
    // Paper 2's setting (K = 25 within r), scaled to this frame's 1-3 mm spacing.
    ExpectRorMatchesPcl(*kinect_, 15.0, 25);
    ExpectRorMatchesPcl(*kinect_, 6.0, 5);
    // A radius equal to an integer mm distance tests the <= at the boundary on quantised depth.
    ExpectRorMatchesPcl(*kinect_, 5.0, 8);
}

TEST_F(OutlierRemovalOnRealData, RadiusMatchesPclOnTableMug) {
    ExpectRorMatchesPcl(*mug_, 5.0, 10);
}

TEST_F(OutlierRemovalOnRealData, StatisticalMatchesPclOnKinectFrame) {
    ExpectSorMatchesPcl(*kinect_, 10, 1.0);  // paper 2: K = 10
    ExpectSorMatchesPcl(*kinect_, 30, 2.0);
}

TEST_F(OutlierRemovalOnRealData, StatisticalMatchesPclOnTableMug) {
    ExpectSorMatchesPcl(*mug_, 8, 0.5);
}

TEST(OutlierRemoval, MatchesPclOnNoisyPipe) {
    const PointCloud cloud = test::MakeNoisyPipe(50000, 21);
    ExpectRorMatchesPcl(cloud, 3.0, 4);
    ExpectSorMatchesPcl(cloud, 16, 2.0);
}

TEST(OutlierRemoval, RadiusBeyondTheCloudKeepsAllAndOneFarBelowItsSpacingKeepsNone) {
    const PointCloud cloud = test::MakeNoisyPipe(3000, 5);
    RadiusOutlierParams params;
    params.min_neighbors = 20;
    params.radius = 1e12;
    const FilterResult all = RemoveRadiusOutliers(cloud, params);
    EXPECT_EQ(all.points_out, cloud.size());
    EXPECT_EQ(all.kept_indices, PclRor(cloud, params.radius, params.min_neighbors));
    // Smaller than a millionth of the cloud's size: finer than the search grid can be.
    params.radius = 1e-6;
    EXPECT_TRUE(PclRor(cloud, params.radius, params.min_neighbors).empty());
    EXPECT_THROW(RemoveRadiusOutliers(cloud, params), InputError);
}

TEST(OutlierRemoval, PointsAllAtOnePlaceAreEachOthersNeighbours) {
    PointCloud cloud;
    cloud.points.assign(30, Eigen::Vector3f(1.0f, 2.0f, 3.0f));
    RadiusOutlierParams params;
    params.radius = 0.5;
    params.min_neighbors = 10;
    const FilterResult ours = RemoveRadiusOutliers(cloud, params);
    EXPECT_EQ(ours.points_out, cloud.size());
    EXPECT_EQ(ours.kept_indices, PclRor(cloud, params.radius, params.min_neighbors));
}

std::size_t CountOffWall(const PointCloud& cloud) {
    std::size_t off = 0;
    for (const auto& p : cloud.points) off += std::abs(std::hypot(p.y(), p.z()) - 275.0f) > 5.0f;
    return off;
}

TEST(OutlierRemoval, AutoRadiusIsFactorTimesResolution) {
    VoxelGridParams voxel;
    voxel.leaf_size = 1.0;
    const PointCloud cloud = VoxelDownsample(test::MakeNoisyPipe(120000, 9), voxel).cloud;
    RadiusOutlierParams params;  // radius 0 = auto
    const FilterResult ours = RemoveRadiusOutliers(cloud, params);
    const double radius = params.radius_factor * EstimatePointResolution(cloud, params.resolution);
    EXPECT_GT(radius, 2.0);
    EXPECT_LT(radius, 6.0);
    EXPECT_EQ(ours.kept_indices, PclRor(cloud, radius, params.min_neighbors));
    EXPECT_NE(ours.detail.find("auto"), std::string::npos) << ours.detail;
    // The defaults keep the wall (this sparse random one loses about 2 %) and remove the isolated
    // points and the small clusters.
    EXPECT_GT(double(ours.points_out), 0.97 * double(cloud.size()));
    EXPECT_LT(CountOffWall(ours.cloud), CountOffWall(cloud) / 2);
}

TEST(OutlierRemoval, AutoMeanKIsReportedAndRemovesArtefacts) {
    VoxelGridParams voxel;
    voxel.leaf_size = 1.0;
    const PointCloud cloud = VoxelDownsample(test::MakeNoisyPipe(120000, 9), voxel).cloud;
    StatisticalOutlierParams params;
    params.multiplier = 2.0;  // PDAL's m, which removes the artefacts of this cloud
    const FilterResult ours = RemoveStatisticalOutliers(cloud, params);
    const auto k_at = ours.detail.find("mean_k=");
    ASSERT_NE(k_at, std::string::npos) << ours.detail;
    const int mean_k = std::stoi(ours.detail.substr(k_at + 7));
    EXPECT_GE(mean_k, 4);
    EXPECT_LE(mean_k, 64);
    EXPECT_EQ(ours.kept_indices, PclSor(cloud, mean_k, 2.0));
}

TEST(OutlierRemoval, ErrorsNameTheKey) {
    const PointCloud cloud = test::MakeNoisyPipe(2000, 1);
    RadiusOutlierParams ror;
    ror.min_neighbors = 0;
    try {
        RemoveRadiusOutliers(cloud, ror);
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "filters.ror: min_neighbors must be >= 1, got 0");
    }
    ror = {};
    ror.radius = -1.0;
    EXPECT_THROW(ror.Validate(), ConfigError);
    ror = {};
    ror.resolution.sample_fraction = 2.0;
    EXPECT_THROW(ror.Validate(), ConfigError);

    StatisticalOutlierParams sor;
    sor.mean_k = -3;
    try {
        sor.Validate();
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "filters.sor: mean_k must be >= 0 (0 = auto), got -3");
    }

    // Every point removed: InputError with PDAL's hint.
    ror = {};
    ror.radius = 0.001;
    ror.min_neighbors = 3;
    try {
        RemoveRadiusOutliers(cloud, ror);
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("larger radius or a smaller min_neighbors"),
                  std::string::npos)
            << e.what();
    }
    sor = {};
    sor.mean_k = 5;
    sor.multiplier = -100.0;
    EXPECT_THROW(RemoveStatisticalOutliers(cloud, sor), InputError);

    PointCloud tiny;
    tiny.points = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
    sor.mean_k = 3;
    sor.multiplier = 1.0;
    EXPECT_THROW(RemoveStatisticalOutliers(tiny, sor), InputError);
    EXPECT_THROW(RemoveRadiusOutliers(PointCloud{}, RadiusOutlierParams{}), InputError);
    tiny.points[1].y() = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(RemoveStatisticalOutliers(tiny, StatisticalOutlierParams{}), InputError);
}

}  // namespace
}  // namespace pipewall
