#include "pipewall/stream/frame_codec.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "pipewall/error.h"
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
        f.pose =
            Eigen::Translation3f(10, 20, 30) * Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY());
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

// Depth error of the quantised codec at `step` mm over the frame's valid pixels (which must stay
// exactly the valid ones), with the message size.
struct QuantizedError {
    double max = 0.0;
    double rms = 0.0;
    std::size_t message_bytes = 0;
};

QuantizedError QuantizedRoundTrip(const Frame& frame, double step) {
    CodecParams params;
    params.codec = FrameCodec::kDepthQuantizedZstd;
    params.quant_step = step;
    const auto message = EncodeFrame(frame, params);
    const DecodedFrame decoded = DecodeFrame(message.data(), message.size());
    QuantizedError e;
    e.message_bytes = message.size();
    double sum_squared = 0.0;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        EXPECT_EQ(frame.points[i].allFinite(), decoded.frame.points[i].allFinite()) << i;
        if (!frame.points[i].allFinite()) continue;
        const double error = std::abs(frame.points[i].z() - decoded.frame.points[i].z());
        e.max = std::max(e.max, error);
        sum_squared += error * error;
    }
    e.rms = std::sqrt(sum_squared / frame.CountValid());
    return e;
}

TEST(FrameCodec, QuantizedDepthErrorIsBoundedByHalfAStep) {
    const Frame& frame = RealDepthFrame();
    for (double step : {1.0, 4.0, 10.0}) {
        const QuantizedError e = QuantizedRoundTrip(frame, step);
        EXPECT_LE(e.max, step / 2 + 1e-3) << "step " << step;
        if (step > 1.0) {
            EXPECT_GT(e.max, step / 2 - 1.0);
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

// Issue 13: a CRC-valid organized points-zstd header for 4096 x 4096 pixels with an empty
// payload (148 bytes in all) made the decoder count valid points over a 2 MB mask it never had.
TEST(FrameCodec, OrganizedPointPayloadShorterThanItsMaskIsRejected) {
    Frame frame = MakeSyntheticFrame(SyntheticFrameParams{});
    CodecParams points;
    points.codec = FrameCodec::kPointsZstd;
    const std::vector<std::uint8_t> message =
        test::WithEmptyPayload(EncodeFrame(frame, points), 4096, 4096);
    ASSERT_LT(message.size(), 160u);
    try {
        DecodeFrame(message.data(), message.size());
        ADD_FAILURE() << "accepted";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("raw size 0 impossible for the frame, got 4096 x 4096"),
                  std::string::npos)
            << e.what();
    }
}

// Found by fuzzing DecodeFrame: a depth frame of 0 x 4294967295 pixels passed the pixel bound
// and spent minutes walking its empty rows.
TEST(FrameCodec, AFrameWithNoPixelsButBillionsOfRowsIsRejected) {
    SyntheticFrameParams small;
    small.width = 7;
    small.height = 5;
    small.intrinsics = CameraIntrinsics{5.0, 5.0, 3.0, 2.0};
    CodecParams depth;
    depth.codec = FrameCodec::kDepthZstd;
    for (const auto& [width, height] : {std::pair<std::uint32_t, std::uint32_t>{0, 0xFFFFFFFFu},
                                        {0xFFFFFFFFu, 0}}) {
        const std::vector<std::uint8_t> message =
            test::WithEmptyPayload(EncodeFrame(MakeSyntheticFrame(small), depth), width, height);
        try {
            DecodeFrame(message.data(), message.size());
            ADD_FAILURE() << "accepted " << width << " x " << height;
        } catch (const IoError& e) {
            EXPECT_NE(std::string(e.what()).find("inconsistent frame size"), std::string::npos)
                << e.what();
        }
    }
}

// The mask bound above is the points codec's: a depth payload is 2 bytes a pixel, which need
// not be a multiple of a point's 12 (7 x 5 pixels are 70 bytes).
TEST(FrameCodec, DepthFramesOfAnySizeStillDecode) {
    SyntheticFrameParams small;
    small.width = 7;
    small.height = 5;
    small.intrinsics = CameraIntrinsics{5.0, 5.0, 3.0, 2.0};
    const Frame frame = MakeSyntheticFrame(small);
    for (FrameCodec codec : {FrameCodec::kDepthZstd, FrameCodec::kDepthQuantizedZstd}) {
        CodecParams params;
        params.codec = codec;
        const std::vector<std::uint8_t> message = EncodeFrame(frame, params);
        const DecodedFrame decoded = DecodeFrame(message.data(), message.size());
        EXPECT_EQ(decoded.frame.width, 7) << FrameCodecName(codec);
        EXPECT_EQ(decoded.frame.points.size(), 35u) << FrameCodecName(codec);
    }
}

Frame SyntheticHeaderFrame() {
    Frame frame = MakeSyntheticFrame(SyntheticFrameParams{});
    frame.camera_id = 5;
    frame.sequence = 77;
    frame.capture_ns = 1'700'000'000'123'456'789;
    frame.pose =
        Eigen::Translation3f(-5, 7, 900) * Eigen::AngleAxisf(1.1f, Eigen::Vector3f::UnitY());
    return frame;
}

TEST(FrameCodec, DepthImageEncodingEqualsEncodingItsBackProjection) {
    const Frame frame = SyntheticHeaderFrame();
    const DepthImage depth = ToDepthImage(frame);
    Frame header = frame;
    header.points.clear();  // not read
    for (FrameCodec codec :
         {FrameCodec::kDepthZstd, FrameCodec::kDepthQuantizedZstd, FrameCodec::kPointsZstd}) {
        CodecParams params;
        params.codec = codec;
        params.quant_step = 6.0;
        std::vector<std::uint8_t> from_depth, from_points;
        EncodeDepthFrame(depth, header, params, SenderStamp{3, 9, false}, from_depth);
        EncodeFrame(frame, params, SenderStamp{3, 9, false}, from_points);
        // Same payload (the header differs only in the measured encode time).
        ASSERT_EQ(from_depth.size(), from_points.size()) << FrameCodecName(codec);
        constexpr std::size_t kHeaderBytes = 148;
        EXPECT_TRUE(std::equal(from_depth.begin() + kHeaderBytes, from_depth.end(),
                               from_points.begin() + kHeaderBytes));
        const DecodedFrame a = DecodeFrame(from_depth.data(), from_depth.size());
        const DecodedFrame b = DecodeFrame(from_points.data(), from_points.size());
        ExpectSameHeader(frame, a.frame);
        EXPECT_TRUE(SamePoints(a.frame.points, b.frame.points)) << FrameCodecName(codec);
        EXPECT_EQ(a.valid_points, frame.CountValid());
        if (codec == FrameCodec::kDepthZstd) {
            EXPECT_TRUE(SamePoints(a.frame.points, frame.points));
        }
    }
}

TEST(FrameCodec, LossyReconstructionErrorOfTheSyntheticSceneIsAtMostHalfAStep) {
    // The synthetic frame is on the mm grid, so the quantised codec's error is the rounding to
    // its step alone: at most step / 2, and reaching it on so many pixels.
    const Frame frame = SyntheticHeaderFrame();
    for (double step : {2.0, 5.0, 16.0}) {
        const QuantizedError e = QuantizedRoundTrip(frame, step);
        EXPECT_LE(e.max, step / 2 + 1e-3) << step;
        EXPECT_GE(e.max, step / 2 - 0.5) << step;
        // Uniform rounding error: rms = step / sqrt(12), within the mm grid's granularity.
        EXPECT_NEAR(e.rms, step / std::sqrt(12.0), 0.15 * step) << step;
        // Coarser steps compress better than the lossless codec.
        EXPECT_LT(e.message_bytes, EncodeFrame(frame, CodecParams{}).size()) << step;
    }
}

TEST(FrameCodec, DecodingWithoutBackProjectionKeepsTheDepthCodesAndReusesBuffers) {
    const Frame frame = SyntheticHeaderFrame();
    CodecParams quantised;
    quantised.codec = FrameCodec::kDepthQuantizedZstd;
    quantised.quant_step = 4.0;
    CodecParams points;
    points.codec = FrameCodec::kPointsZstd;
    const auto lossless_message = EncodeFrame(frame, CodecParams{});
    const auto quantised_message = EncodeFrame(frame, quantised);
    const auto points_message = EncodeFrame(frame, points);
    DecodedFrame out;
    // One DecodedFrame through codecs in turn decodes as fresh ones do.
    for (int round = 0; round < 2; ++round) {
        DecodeFrame(lossless_message.data(), lossless_message.size(), out, false);
        EXPECT_TRUE(out.frame.points.empty());
        EXPECT_EQ(out.depth.depth_mm, ToDepthImage(frame).depth_mm);
        EXPECT_EQ(out.depth_step, 1.0f);
        EXPECT_EQ(out.valid_points, frame.CountValid());
        ExpectSameHeader(frame, out.frame);

        DecodeFrame(points_message.data(), points_message.size(), out, false);
        EXPECT_TRUE(out.depth.depth_mm.empty());
        EXPECT_TRUE(SamePoints(out.frame.points, frame.points));
        EXPECT_EQ(out.valid_points, frame.CountValid());

        DecodeFrame(quantised_message.data(), quantised_message.size(), out, true);
        const DecodedFrame fresh = DecodeFrame(quantised_message.data(), quantised_message.size());
        EXPECT_TRUE(SamePoints(out.frame.points, fresh.frame.points));
        EXPECT_EQ(out.depth_step, 4.0f);
        EXPECT_TRUE(SamePoints(out.frame.points,
                               BackProject(out.depth, out.frame.intrinsics, 4.0f).points));
    }
}

TEST(FrameCodec, InvalidIntrinsicsInAHeaderAreIoErrors) {
    auto message = EncodeFrame(SyntheticHeaderFrame(), CodecParams{});
    // fx sits after magic, version/codec/flags/reserved, three u32 and three 64-bit fields and
    // two u32; the CRC covers the payload only, so this reaches the intrinsics check.
    const double negative = -525.0;
    std::memcpy(message.data() + 4 + 4 + 12 + 24 + 8, &negative, sizeof negative);
    EXPECT_THROW(DecodeFrame(message.data(), message.size()), IoError);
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
