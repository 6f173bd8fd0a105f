#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"
#include "pipewall/stream/frame.h"
#include "pipewall/stream/synthetic_frame.h"
#include "stream_test_support.h"

namespace pipewall {
namespace {

TEST(Frame, OrganizedPcdKeepsTheGridAndFitsTheSidecarIntrinsics) {
    const Frame frame = ReadOrganizedPcd(test::KinectPcd());
    EXPECT_EQ(frame.width, 640);
    EXPECT_EQ(frame.height, 480);
    ASSERT_TRUE(frame.organized);
    const std::size_t valid = frame.CountValid();
    EXPECT_GT(valid, 265000u);
    EXPECT_LT(valid, 280000u);
    const CameraIntrinsics xml =
        ReadIntrinsicsXml(test::KinectDir() + "/frame_20121214T142255.814212_intrinsics.xml");
    EXPECT_EQ(xml.fx, 525.0);
    EXPECT_EQ(xml.cx, 320.0);
    EXPECT_NEAR(frame.intrinsics.fx, xml.fx, 0.01);
    EXPECT_NEAR(frame.intrinsics.fy, xml.fy, 0.01);
    EXPECT_NEAR(frame.intrinsics.cx, xml.cx, 0.01);
    EXPECT_NEAR(frame.intrinsics.cy, xml.cy, 0.01);
    EXPECT_LT(MaxPixelDeviation(frame), 0.05);
    for (const auto& p : frame.points) {
        if (p.allFinite()) {
            EXPECT_GT(p.z(), 600.0f);  // mm, README: z 0.67..1.71 m
            EXPECT_LT(p.z(), 1800.0f);
        }
    }
}

TEST(Frame, DepthTiffBackProjectsOntoThePcdFrame) {
    const Frame from_depth = ReadFrame(test::KinectDepth());
    const Frame from_pcd = ReadOrganizedPcd(test::KinectPcd());
    ASSERT_EQ(from_depth.points.size(), from_pcd.points.size());
    EXPECT_EQ(from_depth.intrinsics.fx, 525.0);
    EXPECT_LT(MaxPixelDeviation(from_depth), 1e-3);
    std::size_t both = 0, close = 0;
    for (std::size_t i = 0; i < from_pcd.points.size(); ++i) {
        if (!from_depth.points[i].allFinite() || !from_pcd.points[i].allFinite()) continue;
        ++both;
        close += (from_depth.points[i] - from_pcd.points[i]).norm() < 1.0f;
    }
    EXPECT_GT(both, 250000u);
    EXPECT_GT(double(close) / both, 0.99);
}

TEST(Frame, DepthImageRoundTripsThroughBackProjection) {
    SyntheticFrameParams params;
    const DepthImage depth = MakeSyntheticDepth(params);
    const DepthImage again = ToDepthImage(BackProject(depth, params.intrinsics));
    EXPECT_EQ(again.depth_mm, depth.depth_mm);
}

TEST(Frame, BadFilesAreIoErrors) {
    EXPECT_THROW(ReadDepthImage("/nonexistent/depth.tiff"), IoError);
    EXPECT_THROW(ReadIntrinsicsXml("/nonexistent/x.xml"), IoError);
    EXPECT_THROW(ReadOrganizedPcd("/nonexistent/x.pcd"), IoError);
    EXPECT_THROW(ToDepthImage(Frame{}), InputError);
}

TEST(SyntheticFrame, PipeDepthAndNoiseFollowTheModel) {
    SyntheticFrameParams params;
    params.dropout_fraction = 0.0;
    params.outlier_fraction = 0.0;
    // The image centre sees the pipe's nearest line.
    EXPECT_DOUBLE_EQ(SyntheticTrueDepth(params, params.intrinsics.cx, params.intrinsics.cy),
                     params.pipe_distance - params.pipe_radius);
    // Top of the image, right edge: the back wall.
    EXPECT_DOUBLE_EQ(SyntheticTrueDepth(params, 639, 0), params.wall_distance);
    const DepthImage depth = MakeSyntheticDepth(params);
    // Noise on the pipe front (z ≈ 1250 mm): sigma = 1.425e-6 × 1250² ≈ 2.2 mm, plus rounding.
    double sum = 0, squared = 0;
    int n = 0;
    for (int v = 200; v < 280; ++v) {
        for (int u = 200; u < 440; ++u) {
            const double error = depth.at(u, v) - SyntheticTrueDepth(params, u, v);
            sum += error;
            squared += error * error;
            ++n;
        }
    }
    const double mean = sum / n, sigma = std::sqrt(squared / n - mean * mean);
    const double z = params.pipe_distance - params.pipe_radius;
    const double expected = std::sqrt(std::pow(params.noise_coefficient * z * z, 2) + 1.0 / 12.0);
    EXPECT_NEAR(mean, 0.0, 0.1);
    EXPECT_NEAR(sigma, expected, 0.1 * expected);
}

TEST(SyntheticFrame, DropoutsAndOutliersAtTheRequestedRates) {
    SyntheticFrameParams params;
    params.dropout_fraction = 0.05;
    const Frame frame = MakeSyntheticFrame(params);
    const double invalid = 1.0 - double(frame.CountValid()) / frame.points.size();
    EXPECT_NEAR(invalid, 0.05, 0.005);
    params.width = 0;
    EXPECT_THROW(params.Validate(), ConfigError);
}

}  // namespace
}  // namespace pipewall
