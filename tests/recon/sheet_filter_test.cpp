#include "pipewall/recon/sheet_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "pipewall/error.h"
#include "support/pipe_sampler.h"

namespace pipewall {
namespace {

using test::kPi;

// One wall of a 100 mm section at 1.2 mm spacing (a voxel-filtered scan's), noise 0.05 mm.
test::PipeSpec Wall100(Wall wall) {
    test::PipeSpec s;
    s.length = 100.0;
    s.spacing = 1.2;
    s.noise = 0.05;
    s.ovality = 0.003;
    s.inner = wall == Wall::kInner;
    s.outer = wall == Wall::kOuter;
    return s;
}

// A Gaussian blob of `count` points centred `distance` mm off `wall` on its open side.
std::size_t AddBlob(PointCloud& cloud, const test::PipeSpec& s, Wall wall, double x, double theta,
                    double distance, double sigma, int count, unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> gauss(0.0, sigma);
    const double open = wall == Wall::kInner ? -1.0 : 1.0;
    const double r = test::SurfaceRadius(s, wall, x, theta) + open * distance;
    for (int k = 0; k < count; ++k) {
        cloud.points.emplace_back(float(x + gauss(rng)), float(r * std::cos(theta) + gauss(rng)),
                                  float(r * std::sin(theta) + gauss(rng)));
    }
    cloud.normals.clear();
    return cloud.points.size();
}

struct Side {
    Wall wall;
    const char* name;
};

class SheetFilter : public ::testing::TestWithParam<Side> {};

INSTANTIATE_TEST_SUITE_P(Walls, SheetFilter,
                         ::testing::Values(Side{Wall::kInner, "inner"}, Side{Wall::kOuter, "outer"}),
                         [](const ::testing::TestParamInfo<Side>& info) {
                             return std::string(info.param.name);
                         });

// Blobs 2 and 4 mm off the wall, far denser than the wall where they are: every blob point off
// the sheet by more than the limit goes, no wall point does.
TEST_P(SheetFilter, RemovesHoveringDebrisKeepsTheWall) {
    const Wall wall = GetParam().wall;
    const test::PipeSpec s = Wall100(wall);
    PointCloud cloud = test::SamplePipe(s).cloud;
    const std::size_t wall_points = cloud.size();
    AddBlob(cloud, s, wall, 40.0, 1.0, 2.0, 0.4, 400, 1);
    AddBlob(cloud, s, wall, 70.0, 4.0, 4.0, 0.8, 400, 2);
    const PointCloud before = cloud;
    const SheetFilterReport report = RemoveOffSheetPoints(cloud, wall);
    EXPECT_EQ(report.points, before.size());
    // The wall's points stay, in order, and come first.
    ASSERT_GE(cloud.size(), wall_points);
    for (std::size_t i = 0; i < wall_points; ++i) ASSERT_EQ(cloud.points[i], before.points[i]) << i;
    // What stays of the blobs lies within the limit of the wall's surface.
    const double open = wall == Wall::kInner ? -1.0 : 1.0;
    for (std::size_t i = wall_points; i < cloud.size(); ++i) {
        const Eigen::Vector3f& p = cloud.points[i];
        const double theta = std::atan2(double(p.z()), double(p.y()));
        const double height = open * (std::hypot(double(p.y()), double(p.z())) -
                                      test::SurfaceRadius(s, wall, p.x(), theta));
        EXPECT_LT(height, 0.5 + 0.1) << "blob point " << i << " kept " << height << " mm off";
    }
    EXPECT_GT(report.removed, 700u);
}

// Pits lie on the material side: even one sharper than the quadric keeps every point; a smooth
// mound on the open side (a tubercle) is part of the sheet.
TEST_P(SheetFilter, KeepsPitsAndTubercles) {
    const Wall wall = GetParam().wall;
    test::PipeSpec s = Wall100(wall);
    s.pits.push_back({wall, 30.0, 2.0, 4.0, 3.0});   // 3 mm deep over 4 mm: sharp
    s.pits.push_back({wall, 60.0, 5.0, 15.0, 5.0});  // wide
    PointCloud cloud = test::SamplePipe(s).cloud;
    const std::size_t with_pits = cloud.size();
    EXPECT_EQ(RemoveOffSheetPoints(cloud, wall).removed, 0u);
    EXPECT_EQ(cloud.size(), with_pits);

    test::PipeSpec mound = Wall100(wall);
    // A negative pit raises the wall toward its open side: 2 mm over 12 mm, smooth.
    mound.pits.push_back({wall, 50.0, 3.0, 12.0, -2.0});
    PointCloud tubercle = test::SamplePipe(mound).cloud;
    const std::size_t n = tubercle.size();
    EXPECT_LE(RemoveOffSheetPoints(tubercle, wall).removed, n / 10000);
}

TEST(SheetFilter, LeavesAWallWithoutDebrisAloneAndValidates) {
    const test::PipeSpec s = Wall100(Wall::kOuter);
    PointCloud cloud = test::SamplePipe(s).cloud;
    const std::size_t n = cloud.size();
    SheetFilterParams off;
    off.enabled = false;
    EXPECT_EQ(RemoveOffSheetPoints(cloud, Wall::kOuter, off).removed, 0u);
    EXPECT_EQ(RemoveOffSheetPoints(cloud, Wall::kOuter).removed, 0u);
    EXPECT_EQ(cloud.size(), n);
    SheetFilterParams bad;
    bad.max_distance = -1.0;
    try {
        RemoveOffSheetPoints(cloud, Wall::kOuter, bad);
        ADD_FAILURE();
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("reconstruction.sheet.max_distance"), std::string::npos);
    }
    EXPECT_THROW(RemoveOffSheetPoints(cloud, Wall::kUnknown), ConfigError);
}

}  // namespace
}  // namespace pipewall
