#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "pipewall/error.h"
#include "pipewall/stream/frame_codec.h"
#include "pipewall/stream/organized_filters.h"
#include "pipewall/stream/synthetic_frame.h"
#include "stream_test_support.h"

namespace pipewall {
namespace {

const Frame& RealDepthFrame() {
    static const Frame frame = [] {
        Frame f = ReadFrame(test::KinectDepth());
        f.camera_id = 3;
        f.sequence = 12345;
        f.capture_ns = 1'700'000'000'000'000'000;
        f.pose = Eigen::Translation3f(10, 20, 30) * Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY());
        return f;
    }();
    return frame;
}

void ExpectSameHeader(const Frame& a, const Frame& b) {
    EXPECT_EQ(a.camera_id, b.camera_id);
    EXPECT_EQ(a.sequence, b.sequence);
    EXPECT_EQ(a.capture_ns, b.capture_ns);
    EXPECT_EQ(a.width, b.width);
    EXPECT_EQ(a.height, b.height);
    EXPECT_EQ(a.organized, b.organized);
    EXPECT_TRUE(a.pose.matrix().isApprox(b.pose.matrix()));
}

// Bit-exact equality with NaN == NaN.
bool SamePoints(const std::vector<Eigen::Vector3f>& a, const std::vector<Eigen::Vector3f>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i) {
        if (a[i].allFinite() != b[i].allFinite()) return false;
        if (a[i].allFinite() && a[i] != b[i]) return false;
    }
    return true;
}

TEST(FrameCodec, DepthZstdIsLosslessOnARealDepthImage) {
    const Frame& frame = RealDepthFrame();
    const auto message = EncodeFrame(frame, CodecParams{}, SenderStamp{7, 1234, true});
    const DecodedFrame decoded = DecodeFrame(message.data(), message.size());
    ExpectSameHeader(frame, decoded.frame);
    EXPECT_TRUE(SamePoints(decoded.frame.points, frame.points));
    EXPECT_EQ(ToDepthImage(decoded.frame).depth_mm, ToDepthImage(frame).depth_mm);
    EXPECT_EQ(decoded.stamp.frames_attempted, 7u);
    EXPECT_EQ(decoded.stamp.filter_us, 1234u);
    EXPECT_TRUE(decoded.stamp.last);
    EXPECT_EQ(decoded.codec, FrameCodec::kDepthZstd);
    // 16-bit depth compresses well below the 12 bytes a point of float xyz needs.
    EXPECT_LT(message.size(), frame.CountValid() * 12 / 4);
}

TEST(FrameCodec, PointsZstdIsBitExactOnOrganizedAndUnorganizedFrames) {
    Frame frame = ReadOrganizedPcd(test::KinectPcd());  // off the mm grid: only this codec is exact
    CodecParams params;
    params.codec = FrameCodec::kPointsZstd;
    auto message = EncodeFrame(frame, params);
    DecodedFrame decoded = DecodeFrame(message.data(), message.size());
    EXPECT_TRUE(SamePoints(decoded.frame.points, frame.points));
    const Frame voxels = FilterFrame(frame, VoxelGridParams{10.0}).frame;
    message = EncodeFrame(voxels, params);
    decoded = DecodeFrame(message.data(), message.size());
    ExpectSameHeader(voxels, decoded.frame);
    EXPECT_TRUE(SamePoints(decoded.frame.points, voxels.points));
    params.codec = FrameCodec::kDepthZstd;
    EXPECT_THROW(EncodeFrame(voxels, params), InputError);
}

TEST(FrameCodec, QuantizedDepthErrorIsBoundedByHalfAStep) {
    const Frame& frame = RealDepthFrame();
    for (double step : {1.0, 4.0, 10.0}) {
        CodecParams params;
        params.codec = FrameCodec::kDepthQuantizedZstd;
        params.quant_step = step;
        const auto message = EncodeFrame(frame, params);
        const DecodedFrame decoded = DecodeFrame(message.data(), message.size());
        double max_error = 0.0;
        for (std::size_t i = 0; i < frame.points.size(); ++i) {
            ASSERT_EQ(frame.points[i].allFinite(), decoded.frame.points[i].allFinite());
            if (!frame.points[i].allFinite()) continue;
            max_error = std::max(max_error, double(std::abs(frame.points[i].z() -
                                                            decoded.frame.points[i].z())));
        }
        EXPECT_LE(max_error, step / 2 + 1e-3) << "step " << step;
        if (step > 1.0) {
            EXPECT_GT(max_error, step / 2 - 1.0);
        }
    }
}

TEST(FrameCodec, MalformedMessagesAreIoErrorsNeverCrashes) {
    const Frame frame = MakeSyntheticFrame(SyntheticFrameParams{});
    const auto message = EncodeFrame(frame, CodecParams{});
    // Every truncation.
    for (std::size_t size = 0; size < message.size(); size += 1 + size / 3) {
        EXPECT_THROW(DecodeFrame(message.data(), size), IoError) << size;
    }
    EXPECT_THROW(DecodeFrame(nullptr, 0), IoError);
    // Seeded single-byte corruptions: header fields or payload (CRC).
    std::mt19937 random(3);
    std::uniform_int_distribution<std::size_t> where(0, message.size() - 1);
    int rejected = 0;
    for (int trial = 0; trial < 300; ++trial) {
        auto damaged = message;
        const std::size_t at = trial < 148 ? std::size_t(trial) : where(random);
        damaged[at] ^= 0x5a;
        try {
            DecodeFrame(damaged.data(), damaged.size());
        } catch (const IoError&) {
            ++rejected;
        }
    }
    // Bytes of the sequence, camera id, timestamps and counters decode into other valid frames.
    EXPECT_GT(rejected, 150);
    std::vector<std::uint8_t> garbage(5000);
    for (auto& byte : garbage) byte = static_cast<std::uint8_t>(random());
    EXPECT_THROW(DecodeFrame(garbage.data(), garbage.size()), IoError);
}

TEST(FrameCodec, ParamsAndNames) {
    CodecParams params;
    params.zstd_level = 0;
    EXPECT_THROW(params.Validate(), ConfigError);
    params = {};
    params.quant_step = 0.5;
    EXPECT_THROW(params.Validate(), ConfigError);
    EXPECT_EQ(ParseFrameCodec("depth-quantized-zstd"), FrameCodec::kDepthQuantizedZstd);
    EXPECT_EQ(FrameCodecName(ParseFrameCodec("points-zstd")), "points-zstd");
    EXPECT_THROW(ParseFrameCodec("png"), ConfigError);
}

}  // namespace
}  // namespace pipewall
