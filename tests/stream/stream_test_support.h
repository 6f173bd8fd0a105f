#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "pipewall/stream/frame.h"
#include "pipewall/stream/synthetic_frame.h"

namespace pipewall::test {

/// The real Kinect frames of PIPEWALL_REAL_DATA_DIR/pcl-kinect-frames.
inline std::string KinectDir() { return std::string(PIPEWALL_REAL_DATA_DIR) + "/pcl-kinect-frames"; }
inline std::string KinectPcd() { return KinectDir() + "/frame_20121214T142255.814212.pcd"; }
inline std::string KinectDepth() { return KinectDir() + "/frame_20121214T142255.814212_depth.tiff"; }
inline std::string MilkPcd() { return KinectDir() + "/milk_cartoon_all_small_clorox.pcd"; }

/// A small synthetic frame (160 x 120) keeps the loopback tests fast.
inline Frame SmallFrame(std::uint32_t seed = 1) {
    SyntheticFrameParams params;
    params.width = 160;
    params.height = 120;
    params.intrinsics = CameraIntrinsics{131.25, 131.25, 80.0, 60.0};
    params.seed = seed;
    return MakeSyntheticFrame(params);
}

/// Indices, among the finite points of `input` in pixel order, of the pixels still finite in
/// `output` (an organized filter result): comparable with FilterResult::kept_indices.
inline std::vector<std::uint32_t> KeptCompactIndices(const Frame& input, const Frame& output) {
    std::vector<std::uint32_t> kept;
    std::uint32_t compact = 0;
    for (std::size_t i = 0; i < input.points.size(); ++i) {
        if (!input.points[i].allFinite()) continue;
        if (output.points[i].allFinite()) kept.push_back(compact);
        ++compact;
    }
    return kept;
}

/// `message` (a frame message) cut to its header, claiming `width` x `height` pixels and an
/// empty payload: raw and payload size 0, and the CRC-32 of nothing (0), so that only the size
/// checks can reject it. The last three u32 of the 148-byte header are raw size, payload size
/// and CRC; width and height are the u32 at bytes 12 and 16.
inline std::vector<std::uint8_t> WithEmptyPayload(std::vector<std::uint8_t> message,
                                                  std::uint32_t width, std::uint32_t height) {
    constexpr std::size_t kHeaderSize = 148;
    message.resize(kHeaderSize);
    std::memcpy(message.data() + 12, &width, 4);
    std::memcpy(message.data() + 16, &height, 4);
    std::memset(message.data() + kHeaderSize - 12, 0, 12);
    return message;
}

/// `message` (a frame message) with its sender's encode time set to `encode_us`: EncodeFrame
/// writes the time it measured, which a busy machine makes tens of ms, and the merger's clock
/// estimate counts it (the u32 at byte 48 of the header, outside the CRC).
inline std::vector<std::uint8_t> WithEncodeTime(std::vector<std::uint8_t> message,
                                                std::uint32_t encode_us) {
    std::memcpy(message.data() + 48, &encode_us, 4);
    return message;
}

}  // namespace pipewall::test
