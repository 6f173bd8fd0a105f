#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/stream/frame.h"

namespace pipewall {

/// How a frame is compressed for the network.
enum class FrameCodec : std::uint8_t {
    /// Lossless for any frame: a validity bit per pixel (organized frames) and the float xyz of
    /// the finite points, zstd-compressed. Decodes bit for bit.
    kPointsZstd = 1,
    /// Lossless for depth images: the 16-bit depth (round(z) mm, 0 = invalid) with row-wise delta
    /// prediction, zigzag-coded and split into a low-byte and a high-byte plane, zstd-compressed;
    /// the receiver back-projects it with the frame's intrinsics.
    /// Decodes to exactly BackProject(ToDepthImage(frame)); organized frames only.
    kDepthZstd = 2,
    /// Lossy: depth quantised to round(z / quant_step) steps, then as kDepthZstd. The depth error
    /// is at most quant_step / 2 (plus the mm rounding of off-grid frames); organized frames only.
    kDepthQuantizedZstd = 3,
};

/// Codec settings of a sender.
struct CodecParams {
    FrameCodec codec = FrameCodec::kDepthZstd;  ///< which codec
    int zstd_level = 1;       ///< zstd level, 1..19 (1: fastest, enough for 30 fps × 8 cameras)
    double quant_step = 4.0;  ///< kDepthQuantizedZstd step, mm, in [1, 1000]

    /// Throws ConfigError `stream.codec: ...` naming the offending field.
    void Validate() const;
};

/// What a sender tells the merger about itself in every message.
struct SenderStamp {
    std::uint64_t frames_attempted = 0;  ///< frames this sender has acquired so far, this one included
    std::uint32_t filter_us = 0;         ///< filter time of this frame, µs
    bool last = false;                   ///< the sender stops after this frame
    /// A catch-up frame at reduced density (SenderParams::behind): the sender fell behind.
    bool reduced = false;
};

/// A frame as decoded from a message.
struct DecodedFrame {
    /// The reconstructed frame (header fields included). Its points stay empty when a depth
    /// codec's message was decoded without back-projection (DecodeFrame's `back_project`).
    Frame frame;
    FrameCodec codec{};         ///< codec it was sent with
    SenderStamp stamp;          ///< the sender's counters
    std::uint32_t encode_us = 0;  ///< the sender's encode time, µs
    std::size_t message_bytes = 0;  ///< size of the message
    /// Depth codecs: the transmitted depth codes (0 = invalid); a pixel's depth is its code ×
    /// `depth_step` mm, and frame.points, when built, is BackProject(depth, intrinsics, step).
    /// Empty for kPointsZstd.
    DepthImage depth;
    float depth_step = 1.0f;       ///< mm per depth code (1 for kDepthZstd)
    std::size_t valid_points = 0;  ///< finite points of the frame (non-zero codes, for depth codecs)
};

/// Serialises and compresses a frame into one self-describing message (fixed header with a
/// CRC-32 of the payload, then the payload). Throws ConfigError on invalid params, InputError
/// when a depth codec gets an unorganized frame.
std::vector<std::uint8_t> EncodeFrame(const Frame& frame, const CodecParams& params,
                                      const SenderStamp& stamp = {});

/// EncodeFrame into `message`, reusing its capacity (a sender's loop allocates nothing per frame;
/// the zstd context and scratch buffers are kept per thread).
void EncodeFrame(const Frame& frame, const CodecParams& params, const SenderStamp& stamp,
                 std::vector<std::uint8_t>& message);

/// The message EncodeFrame makes of BackProject(depth, header.intrinsics) carrying header's
/// camera, sequence, capture time and pose (header.points is not read), without building the
/// float points: a depth camera's fast path. Same errors as EncodeFrame.
void EncodeDepthFrame(const DepthImage& depth, const Frame& header, const CodecParams& params,
                      const SenderStamp& stamp, std::vector<std::uint8_t>& message);

/// Decodes a message of EncodeFrame. Every malformed, truncated or corrupted message throws
/// IoError `stream.codec: ...` (bad magic, version, codec, sizes, intrinsics, CRC, zstd
/// failure); it never reads out of bounds.
DecodedFrame DecodeFrame(const std::uint8_t* data, std::size_t size);

/// DecodeFrame into `out`, reusing its buffers' capacity. With `back_project` false, a depth
/// codec's frame gets no points (only `depth`, `depth_step` and `valid_points`): a merger
/// back-projects and transforms them in one pass. Same errors as DecodeFrame; `out` is
/// unspecified after one.
void DecodeFrame(const std::uint8_t* data, std::size_t size, DecodedFrame& out,
                 bool back_project = true);

/// The identity of a frame message, read from its header alone.
struct FrameMessageId {
    std::uint32_t camera_id = 0;
    std::uint64_t sequence = 0;
    std::int64_t capture_ns = 0;
    std::size_t message_bytes = 0;  ///< the whole message's size its header states
};

/// Frame message header bytes: PeekFrameMessage needs this many.
constexpr std::size_t kFrameMessageHeaderBytes = 148;

/// Reads camera, instant, capture time and size of a message of EncodeFrame from its header
/// alone (`size` may be just the header's). Throws IoError when it is shorter than a header or
/// not a frame message.
FrameMessageId PeekFrameMessage(const std::uint8_t* data, std::size_t size);

/// Rewrites the capture instant, capture time and last-frame mark in the header of a message of
/// EncodeFrame, in place (a replayed recording gets the instants of its replay; the CRC covers
/// the payload only). Throws IoError when `message` is shorter than a header or not a frame
/// message.
void RestampFrameMessage(std::vector<std::uint8_t>& message, std::uint64_t sequence,
                         std::int64_t capture_ns, bool last);

/// "points-zstd", "depth-zstd", "depth-quantized-zstd".
std::string FrameCodecName(FrameCodec codec);

/// Inverse of FrameCodecName; throws ConfigError listing the names.
FrameCodec ParseFrameCodec(const std::string& name);

}  // namespace pipewall
