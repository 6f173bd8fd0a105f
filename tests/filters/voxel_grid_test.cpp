#include "pipewall/filters/voxel_grid.h"

#include <gtest/gtest.h>
#include <pcl/filters/voxel_grid.h>

#include <array>
#include <cstdio>
#include <cmath>
#include <map>
#include <random>

#include "filter_test_support.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

struct Voxel {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double max_abs = 0.0;  // largest |coordinate| summed, for PCL's float rounding bound
    std::size_t count = 0;
};

// Direct recount: PCL's voxel definition (float floor of p * float(1/leaf)), double sums, voxels
// keyed (z, y, x) so the map iterates in PCL's output order.
std::map<std::array<std::int64_t, 3>, Voxel> Recount(const PointCloud& cloud, float leaf) {
    const float inverse = 1.0f / leaf;
    std::map<std::array<std::int64_t, 3>, Voxel> voxels;
    for (const auto& p : cloud.points) {
        const std::array<std::int64_t, 3> key{std::int64_t(std::floor(p.z() * inverse)),
                                              std::int64_t(std::floor(p.y() * inverse)),
                                              std::int64_t(std::floor(p.x() * inverse))};
        Voxel& v = voxels[key];
        v.sum += p.cast<double>();
        v.max_abs = std::max<double>(v.max_abs, p.cwiseAbs().maxCoeff());
        ++v.count;
    }
    return voxels;
}

constexpr double kFloatEps = 1.1920929e-7;

// Our centroids are double sums rounded once to float.
void ExpectMatchesRecount(const PointCloud& out,
                          const std::map<std::array<std::int64_t, 3>, Voxel>& voxels) {
    ASSERT_EQ(out.size(), voxels.size());
    std::size_t i = 0;
    for (const auto& [key, v] : voxels) {
        const Eigen::Vector3d centroid = v.sum / double(v.count);
        const double tolerance = 1e-6 + kFloatEps * v.max_abs;
        ASSERT_LE((out.points[i].cast<double>() - centroid).cwiseAbs().maxCoeff(), tolerance)
            << "voxel " << i << " of " << v.count << " points";
        ++i;
    }
}

// PCL sums in float, in an order its unstable sort picks: error up to ~count ulps of the
// coordinates (which at 1000-3000 mm is itself 1e-4-2.4e-4 mm per ulp).
void ExpectPclMatchesRecount(const pcl::PointCloud<pcl::PointXYZ>& pcl_out,
                             const std::map<std::array<std::int64_t, 3>, Voxel>& voxels,
                             double base_tolerance) {
    ASSERT_EQ(pcl_out.size(), voxels.size());
    std::size_t i = 0;
    for (const auto& [key, v] : voxels) {
        const Eigen::Vector3d centroid = v.sum / double(v.count);
        const Eigen::Vector3d pcl_point(pcl_out[i].x, pcl_out[i].y, pcl_out[i].z);
        const double tolerance = base_tolerance + 2.0 * double(v.count) * kFloatEps * v.max_abs;
        ASSERT_LE((pcl_point - centroid).cwiseAbs().maxCoeff(), tolerance) << "voxel " << i;
        ++i;
    }
}

pcl::PointCloud<pcl::PointXYZ> PclVoxelGrid(const PointCloud& cloud, float leaf) {
    pcl::VoxelGrid<pcl::PointXYZ> grid;
    grid.setInputCloud(test::ToPcl(cloud));
    grid.setLeafSize(leaf, leaf, leaf);
    pcl::PointCloud<pcl::PointXYZ> out;
    grid.filter(out);
    return out;
}

void ExpectSameAsPcl(const PointCloud& cloud, float leaf, double base_tolerance) {
    VoxelGridParams params;
    params.leaf_size = leaf;
    const FilterResult ours = VoxelDownsample(cloud, params);
    const auto pcl_out = PclVoxelGrid(cloud, leaf);
    const auto voxels = Recount(cloud, leaf);
    EXPECT_EQ(ours.points_out, pcl_out.size());
    EXPECT_EQ(ours.points_in, cloud.size());
    EXPECT_TRUE(ours.kept_indices.empty());
    ExpectMatchesRecount(ours.cloud, voxels);
    ExpectPclMatchesRecount(pcl_out, voxels, base_tolerance);
    // Same order as PCL, point by point.
    double worst = 0.0;
    for (std::size_t i = 0; i < pcl_out.size(); ++i) {
        worst = std::max<double>(
            worst, (ours.cloud.points[i] - pcl_out[i].getVector3fMap()).cwiseAbs().maxCoeff());
    }
    ::testing::Test::RecordProperty("max_abs_difference_to_pcl", std::to_string(worst));
    std::printf("leaf %g: %zu voxels, max |ours - pcl| = %.3g\n", leaf, pcl_out.size(), worst);
}

TEST(VoxelDownsample, MatchesPclOnKinectFrameInMetres) {
    // Native units: coordinates near 1, so PCL's float sums are good to ~1e-7 and 1e-4 holds easily.
    const PointCloud cloud = test::LoadRealCloud("pcl-kinect-frames/frame_20121214T142255.814212.pcd", 1.0f);
    ASSERT_GT(cloud.size(), 200000u);
    ExpectSameAsPcl(cloud, 0.01f, 1e-4);
}

TEST(VoxelDownsample, MatchesPclOnKinectFrameInMillimetres) {
    const PointCloud cloud = test::LoadRealCloud("pcl-kinect-frames/milk_cartoon_all_small_clorox.pcd", 1000.0f);
    ExpectSameAsPcl(cloud, 5.0f, 1e-4);
}

TEST(VoxelDownsample, MatchesPclOnTableMug) {
    const PointCloud cloud = test::LoadRealCloud("gpd-table-mug/table_mug.pcd", 1.0f);
    ASSERT_GT(cloud.size(), 100000u);
    ExpectSameAsPcl(cloud, 0.005f, 1e-4);
}

TEST(VoxelDownsample, MatchesPclOnNoisyPipeAtPaperLeafSizes) {
    const PointCloud cloud = test::MakeNoisyPipe(100000, 5);
    for (float leaf : {0.8f, 1.0f, 1.2f}) ExpectSameAsPcl(cloud, leaf, 1e-4);
}

TEST(VoxelDownsample, AveragesAndRenormalisesNormals) {
    PointCloud cloud;
    cloud.points = {{0.1f, 0.1f, 0.1f}, {0.3f, 0.3f, 0.3f}, {5.5f, 0.5f, 0.5f}, {5.6f, 0.5f, 0.5f}};
    cloud.normals = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0, 0, -1}};
    VoxelGridParams params;
    params.leaf_size = 1.0;
    const FilterResult result = VoxelDownsample(cloud, params);
    ASSERT_EQ(result.points_out, 2u);
    ASSERT_TRUE(result.cloud.has_normals());
    EXPECT_TRUE(result.cloud.points[0].isApprox(Eigen::Vector3f(0.2f, 0.2f, 0.2f)));
    EXPECT_TRUE(result.cloud.normals[0].isApprox(Eigen::Vector3f(1, 1, 0).normalized()));
    EXPECT_EQ(result.cloud.normals[1], Eigen::Vector3f::Zero());  // opposite normals cancel
}

// PCL hands back the unfiltered input when its 32-bit voxel index would overflow; the 64-bit keys
// do not, and a direct recount is the oracle.
TEST(VoxelDownsample, DownsamplesWhereThePclIndexWouldOverflow) {
    std::mt19937 rng(42);
    std::uniform_real_distribution<float> coordinate(-1000.0f, 1000.0f);
    std::uniform_int_distribution<int> copies(1, 4);
    PointCloud cloud;
    for (int i = 0; i < 5000; ++i) {
        const Eigen::Vector3f base(coordinate(rng), coordinate(rng), coordinate(rng));
        const int n = copies(rng);
        for (int c = 0; c < n; ++c) cloud.points.push_back(base);  // same 1 µm voxel
    }
    const float leaf = 0.001f;  // 2e6 voxels a side: 8e18 cells
    EXPECT_EQ(PclVoxelGrid(cloud, leaf).size(), cloud.size());
    VoxelGridParams params;
    params.leaf_size = leaf;
    const FilterResult result = VoxelDownsample(cloud, params);
    const auto voxels = Recount(cloud, leaf);
    EXPECT_LT(voxels.size(), cloud.size());
    ExpectMatchesRecount(result.cloud, voxels);
}

TEST(VoxelDownsample, RefusesGridsBeyond64BitKeys) {
    PointCloud cloud;
    cloud.points = {{-1e6f, -1e6f, -1e6f}, {1e6f, 1e6f, 1e6f}};
    VoxelGridParams params;
    params.leaf_size = 1e-4;  // 2e10 voxels a side
    try {
        VoxelDownsample(cloud, params);
        FAIL() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("filters.voxelgrid: leaf_size too small"),
                  std::string::npos)
            << e.what();
    }
}

TEST(VoxelDownsample, RejectsBadLeafAndInput) {
    VoxelGridParams params;
    params.leaf_size = -2.0;
    try {
        params.Validate();
        FAIL() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_STREQ(e.what(), "filters.voxelgrid: leaf_size must be > 0, got -2");
    }
    params.leaf_size = std::nan("");
    EXPECT_THROW(params.Validate(), ConfigError);
    EXPECT_THROW(VoxelDownsample(PointCloud{}, VoxelGridParams{}), InputError);
    PointCloud nan_cloud;
    nan_cloud.points = {{0, std::numeric_limits<float>::infinity(), 0}};
    EXPECT_THROW(VoxelDownsample(nan_cloud, VoxelGridParams{}), InputError);
}

}  // namespace
}  // namespace pipewall
