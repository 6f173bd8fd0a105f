#include "pipewall/stream/frame.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "pipewall/error.h"
#include "pipewall/stream/synthetic_frame.h"
#include "scratch_dir.h"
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

// OpenImageIO, which read the depth images before libpng and libtiff did, is the oracle here.
DepthImage ReadWithOiio(const std::string& path) {
    DepthImage depth;
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return depth;
    depth.width = in->spec().width;
    depth.height = in->spec().height;
    depth.depth_mm.resize(std::size_t(depth.width) * depth.height);
    EXPECT_TRUE(in->read_image(0, 0, 0, 1, OIIO::TypeDesc::UINT16, depth.depth_mm.data()));
    return depth;
}

void WriteWithOiio(const std::string& path, const OIIO::ImageSpec& spec, const void* pixels) {
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out && out->open(path, spec) && out->write_image(spec.format, pixels) &&
                out->close())
        << OIIO::geterror();
}

void ExpectIoErrorSaying(const std::string& path, const std::string& what) {
    try {
        ReadDepthImage(path);
        ADD_FAILURE() << "read " << path;
    } catch (const IoError& e) {
        EXPECT_EQ(std::string(e.what()).rfind(path + ": " + what, 0), 0u) << e.what();
    }
}

TEST(Frame, RealDepthTiffReadsAsOpenImageIOReadsIt) {
    const DepthImage depth = ReadDepthImage(test::KinectDepth());
    const DepthImage oiio = ReadWithOiio(test::KinectDepth());
    EXPECT_EQ(depth.width, 640);
    EXPECT_EQ(depth.height, 480);
    EXPECT_EQ(depth.depth_mm, oiio.depth_mm);
}

// A synthetic depth image with values above 32767 (the sign bit of a 16-bit sample) written as
// 16-bit PNG (interlaced too) and as striped and tiled TIFF reads back exactly.
TEST(Frame, SixteenBitPngAndTiffDepthImagesReadBackExactly) {
    const std::filesystem::path dir = test::ScratchDir("pipewall_frame_test");
    std::filesystem::create_directories(dir);
    DepthImage depth = MakeSyntheticDepth(SyntheticFrameParams{});
    depth.depth_mm[1] = 65535;
    depth.depth_mm[2] = 40000;
    OIIO::ImageSpec spec(depth.width, depth.height, 1, OIIO::TypeDesc::UINT16);
    for (const std::string name : {"d.png", "interlaced.png", "d.tiff", "tiled.tif"}) {
        OIIO::ImageSpec file_spec = spec;
        if (name == "interlaced.png") file_spec.attribute("png:interlace", 1);
        if (name == "tiled.tif") {
            file_spec.tile_width = 64;  // 640 x 480 in 64 x 64 tiles: partial tiles at the bottom
            file_spec.tile_height = 64;
        }
        const std::string path = (dir / name).string();
        WriteWithOiio(path, file_spec, depth.depth_mm.data());
        const DepthImage read = ReadDepthImage(path);
        EXPECT_EQ(read.width, depth.width) << name;
        EXPECT_EQ(read.height, depth.height) << name;
        EXPECT_EQ(read.depth_mm, depth.depth_mm) << name;
    }
    std::filesystem::remove_all(dir);
}

TEST(Frame, DepthImagesOfOtherSamplesOrFormatsAreIoErrorsNamingTheFile) {
    const std::filesystem::path dir = test::ScratchDir("pipewall_frame_test");
    std::filesystem::create_directories(dir);
    const std::vector<std::uint8_t> bytes(4 * 3 * 3, 7);
    const std::string grey8 = (dir / "grey8.png").string();
    WriteWithOiio(grey8, OIIO::ImageSpec(4, 3, 1, OIIO::TypeDesc::UINT8), bytes.data());
    ExpectIoErrorSaying(grey8, "a depth image needs 16-bit unsigned samples, got 8-bit unsigned");
    const std::string rgb = (dir / "rgb.tiff").string();
    WriteWithOiio(rgb, OIIO::ImageSpec(4, 3, 3, OIIO::TypeDesc::UINT8), bytes.data());
    ExpectIoErrorSaying(rgb, "a depth image needs 1 channel, got 3");
    const std::vector<float> floats(4 * 3, 1.0f);
    const std::string float_tiff = (dir / "float.tif").string();
    WriteWithOiio(float_tiff, OIIO::ImageSpec(4, 3, 1, OIIO::TypeDesc::FLOAT), floats.data());
    ExpectIoErrorSaying(float_tiff,
                        "a depth image needs 16-bit unsigned samples, got 32-bit other");

    const std::string text = (dir / "depth.png").string();
    std::ofstream(text) << "not an image";
    ExpectIoErrorSaying(text, "cannot open depth image, got neither a PNG nor a TIFF file");
    ExpectIoErrorSaying((dir / "absent.png").string(), "cannot open depth image, got ");

    // Truncated in their pixels: libpng's and libtiff's own messages.
    DepthImage depth = MakeSyntheticDepth(SyntheticFrameParams{});
    for (const std::string name : {"cut.png", "cut.tiff"}) {
        const std::string path = (dir / name).string();
        WriteWithOiio(path, OIIO::ImageSpec(depth.width, depth.height, 1, OIIO::TypeDesc::UINT16),
                      depth.depth_mm.data());
        std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
        try {
            ReadDepthImage(path);
            ADD_FAILURE() << "read " << path;
        } catch (const IoError& e) {
            EXPECT_EQ(std::string(e.what()).rfind(path + ": cannot", 0), 0u) << e.what();
        }
    }
    std::filesystem::remove_all(dir);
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
