#include "pipewall/stream/frame_codec.h"

#include <zlib.h>
#include <zstd.h>

#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr std::uint32_t kMagic = 0x31465750;  // "PWF1"
constexpr std::uint8_t kVersion = 1;
constexpr std::uint8_t kFlagOrganized = 1;
constexpr std::uint8_t kFlagLast = 2;
// A frame larger than this is malformed (4096 × 4096 pixels).
constexpr std::uint64_t kMaxPixels = 4096ull * 4096ull;
constexpr const char* kWhere = "stream.codec: ";

struct Header {
    std::uint32_t magic = kMagic;
    std::uint8_t version = kVersion;
    std::uint8_t codec = 0;
    std::uint8_t flags = 0;
    std::uint8_t reserved = 0;
    std::uint32_t camera_id = 0;
    std::uint32_t width = 0;
    std::uint32_t height = 0;
    std::uint64_t sequence = 0;
    std::int64_t capture_ns = 0;
    std::uint64_t frames_attempted = 0;
    std::uint32_t filter_us = 0;
    std::uint32_t encode_us = 0;
    double intrinsics[4] = {};
    float pose[12] = {};  // rows of the 3 × 4 rigid transform
    float quant_step = 0;
    std::uint32_t raw_size = 0;      // payload size before zstd
    std::uint32_t payload_size = 0;  // zstd bytes following the header
    std::uint32_t crc = 0;           // CRC-32 of those bytes
};

// Field by field so the layout does not depend on padding; x86 and ARM are little-endian.
class Writer {
   public:
    explicit Writer(std::uint8_t* out) : out_(out) {}
    template <class T>
    void Put(const T& value) {
        std::memcpy(out_ + offset_, &value, sizeof(T));
        offset_ += sizeof(T);
    }
    std::size_t offset() const { return offset_; }

   private:
    std::uint8_t* out_;
    std::size_t offset_ = 0;
};

class Reader {
   public:
    explicit Reader(const std::uint8_t* in) : in_(in) {}
    template <class T>
    void Get(T& value) {
        std::memcpy(&value, in_ + offset_, sizeof(T));
        offset_ += sizeof(T);
    }

   private:
    const std::uint8_t* in_;
    std::size_t offset_ = 0;
};

template <class Io, class H>
void VisitHeader(Io& io, H& h) {
    io.Get(h.magic), io.Get(h.version), io.Get(h.codec), io.Get(h.flags), io.Get(h.reserved);
    io.Get(h.camera_id), io.Get(h.width), io.Get(h.height), io.Get(h.sequence);
    io.Get(h.capture_ns), io.Get(h.frames_attempted), io.Get(h.filter_us), io.Get(h.encode_us);
    for (auto& value : h.intrinsics) io.Get(value);
    for (auto& value : h.pose) io.Get(value);
    io.Get(h.quant_step), io.Get(h.raw_size), io.Get(h.payload_size), io.Get(h.crc);
}

// Adapts Writer::Put to VisitHeader's Get calls.
struct PutAdapter {
    Writer& writer;
    template <class T>
    void Get(const T& value) {
        writer.Put(value);
    }
};

constexpr std::size_t kHeaderSize = 4 + 4 * 1 + 3 * 4 + 3 * 8 + 2 * 4 + 4 * 8 + 12 * 4 + 4 * 4;

[[noreturn]] void Malformed(const std::string& what) { throw IoError(kWhere + what); }

std::uint32_t Crc(const std::uint8_t* data, std::size_t size) {
    return static_cast<std::uint32_t>(crc32(0L, data, static_cast<uInt>(size)));
}

std::vector<std::uint8_t> DepthPayload(const Frame& frame, double step) {
    const DepthImage depth = ToDepthImage(frame);
    std::vector<std::uint8_t> raw(depth.depth_mm.size() * 2);
    std::uint16_t* out = reinterpret_cast<std::uint16_t*>(raw.data());
    for (int v = 0; v < depth.height; ++v) {
        std::uint16_t previous = 0;
        for (int u = 0; u < depth.width; ++u) {
            const std::size_t i = std::size_t(v) * depth.width + u;
            std::uint16_t value = depth.depth_mm[i];
            if (step != 1.0 && value != 0) {
                // 0 stays "invalid": a tiny depth quantises to step 1.
                value = static_cast<std::uint16_t>(
                    std::max(1L, std::lround(frame.points[i].z() / step)));
            }
            out[i] = static_cast<std::uint16_t>(value - previous);  // wraps, undone on decode
            previous = value;
        }
    }
    return raw;
}

std::vector<std::uint8_t> PointsPayload(const Frame& frame) {
    std::vector<std::uint8_t> raw;
    std::size_t valid = frame.CountValid();
    const std::size_t mask_bytes = frame.organized ? (frame.points.size() + 7) / 8 : 0;
    raw.resize(mask_bytes + valid * 12);
    std::uint8_t* xyz = raw.data() + mask_bytes;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        const Eigen::Vector3f& p = frame.points[i];
        if (!p.allFinite()) continue;
        if (frame.organized) raw[i / 8] |= std::uint8_t(1u << (i % 8));
        std::memcpy(xyz, p.data(), 12);
        xyz += 12;
    }
    return raw;
}

}  // namespace

void CodecParams::Validate() const {
    const auto fail = [](const char* what, double value) {
        std::ostringstream message;
        message << kWhere << what << ", got " << value;
        throw ConfigError(message.str());
    };
    if (codec != FrameCodec::kPointsZstd && codec != FrameCodec::kDepthZstd &&
        codec != FrameCodec::kDepthQuantizedZstd) {
        fail("unknown codec", static_cast<int>(codec));
    }
    if (zstd_level < 1 || zstd_level > 19) fail("zstd_level must be in [1, 19]", zstd_level);
    if (!(quant_step >= 1.0 && quant_step <= 1000.0)) {
        fail("quant_step must be in [1, 1000] mm", quant_step);
    }
}

std::vector<std::uint8_t> EncodeFrame(const Frame& frame, const CodecParams& params,
                                      const SenderStamp& stamp) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    if (params.codec != FrameCodec::kPointsZstd && !frame.organized) {
        throw InputError(std::string(kWhere) + FrameCodecName(params.codec) +
                         " needs an organized frame, got " + std::to_string(frame.points.size()) +
                         " unorganized points");
    }
    if (std::uint64_t(frame.width) * std::uint64_t(std::max(frame.height, 0)) > kMaxPixels ||
        frame.points.size() != std::size_t(frame.width) * std::size_t(frame.height)) {
        throw InputError(std::string(kWhere) + "frame size does not match its points, got " +
                         std::to_string(frame.width) + " x " + std::to_string(frame.height) +
                         " for " + std::to_string(frame.points.size()) + " points");
    }
    const double step = params.codec == FrameCodec::kDepthQuantizedZstd ? params.quant_step : 1.0;
    const std::vector<std::uint8_t> raw =
        params.codec == FrameCodec::kPointsZstd ? PointsPayload(frame) : DepthPayload(frame, step);

    std::vector<std::uint8_t> message(kHeaderSize + ZSTD_compressBound(raw.size()));
    const std::size_t compressed = ZSTD_compress(message.data() + kHeaderSize,
                                                 message.size() - kHeaderSize, raw.data(),
                                                 raw.size(), params.zstd_level);
    if (ZSTD_isError(compressed)) {
        throw IoError(std::string(kWhere) + "zstd compression failed, got " +
                      ZSTD_getErrorName(compressed));
    }
    message.resize(kHeaderSize + compressed);

    Header h;
    h.codec = static_cast<std::uint8_t>(params.codec);
    h.flags = (frame.organized ? kFlagOrganized : 0) | (stamp.last ? kFlagLast : 0);
    h.camera_id = frame.camera_id;
    h.width = static_cast<std::uint32_t>(frame.width);
    h.height = static_cast<std::uint32_t>(frame.height);
    h.sequence = frame.sequence;
    h.capture_ns = frame.capture_ns;
    h.frames_attempted = stamp.frames_attempted;
    h.filter_us = stamp.filter_us;
    const CameraIntrinsics& k = frame.intrinsics;
    h.intrinsics[0] = k.fx, h.intrinsics[1] = k.fy, h.intrinsics[2] = k.cx, h.intrinsics[3] = k.cy;
    const Eigen::Matrix<float, 3, 4> pose = frame.pose.matrix().topRows<3>();
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) h.pose[r * 4 + c] = pose(r, c);
    }
    h.quant_step = static_cast<float>(step);
    h.raw_size = static_cast<std::uint32_t>(raw.size());
    h.payload_size = static_cast<std::uint32_t>(compressed);
    h.crc = Crc(message.data() + kHeaderSize, compressed);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    h.encode_us = static_cast<std::uint32_t>(std::lround(seconds * 1e6));
    Writer writer(message.data());
    PutAdapter put{writer};
    VisitHeader(put, h);
    return message;
}

DecodedFrame DecodeFrame(const std::uint8_t* data, std::size_t size) {
    if (data == nullptr || size < kHeaderSize) {
        Malformed("message shorter than the header, got " + std::to_string(size) + " bytes");
    }
    Header h;
    Reader reader(data);
    VisitHeader(reader, h);
    if (h.magic != kMagic) Malformed("bad magic, got " + std::to_string(h.magic));
    if (h.version != kVersion) Malformed("unknown version, got " + std::to_string(h.version));
    const auto codec = static_cast<FrameCodec>(h.codec);
    if (codec != FrameCodec::kPointsZstd && codec != FrameCodec::kDepthZstd &&
        codec != FrameCodec::kDepthQuantizedZstd) {
        Malformed("unknown codec, got " + std::to_string(h.codec));
    }
    const bool organized = (h.flags & kFlagOrganized) != 0;
    const std::uint64_t pixels = std::uint64_t(h.width) * h.height;
    if (pixels > kMaxPixels || (!organized && h.height != 1 && pixels != 0) ||
        (codec != FrameCodec::kPointsZstd && !organized)) {
        Malformed("inconsistent frame size, got " + std::to_string(h.width) + " x " +
                  std::to_string(h.height));
    }
    if (std::uint64_t(h.payload_size) != size - kHeaderSize) {
        Malformed("payload size " + std::to_string(h.payload_size) + " does not match, got " +
                  std::to_string(size - kHeaderSize) + " bytes");
    }
    const std::uint8_t* payload = data + kHeaderSize;
    if (Crc(payload, h.payload_size) != h.crc) Malformed("CRC mismatch, got a corrupted payload");
    const std::uint64_t expected_raw = codec == FrameCodec::kPointsZstd
                                           ? (organized ? (pixels + 7) / 8 : 0) +
                                                 12 * pixels  // upper bound for organized frames
                                           : 2 * pixels;
    if (h.raw_size > expected_raw ||
        (codec != FrameCodec::kPointsZstd && h.raw_size != expected_raw) ||
        (codec == FrameCodec::kPointsZstd && !organized && h.raw_size != expected_raw)) {
        Malformed("raw size " + std::to_string(h.raw_size) + " impossible for the frame, got " +
                  std::to_string(h.width) + " x " + std::to_string(h.height));
    }
    std::vector<std::uint8_t> raw(h.raw_size);
    const std::size_t got = ZSTD_decompress(raw.data(), raw.size(), payload, h.payload_size);
    if (ZSTD_isError(got) || got != raw.size()) {
        Malformed(std::string("zstd payload does not decode to ") + std::to_string(raw.size()) +
                  " bytes, got " + (ZSTD_isError(got) ? ZSTD_getErrorName(got) : std::to_string(got)));
    }

    DecodedFrame decoded;
    decoded.codec = codec;
    decoded.message_bytes = size;
    decoded.encode_us = h.encode_us;
    decoded.stamp.frames_attempted = h.frames_attempted;
    decoded.stamp.filter_us = h.filter_us;
    decoded.stamp.last = (h.flags & kFlagLast) != 0;
    Frame& frame = decoded.frame;
    frame.camera_id = h.camera_id;
    frame.sequence = h.sequence;
    frame.capture_ns = h.capture_ns;
    frame.width = static_cast<int>(h.width);
    frame.height = static_cast<int>(h.height);
    frame.organized = organized;
    frame.intrinsics = CameraIntrinsics{h.intrinsics[0], h.intrinsics[1], h.intrinsics[2],
                                        h.intrinsics[3]};
    Eigen::Matrix4f pose = Eigen::Matrix4f::Identity();
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) pose(r, c) = h.pose[r * 4 + c];
    }
    if (!pose.allFinite()) Malformed("pose is not finite, got NaN or infinity");
    frame.pose = Eigen::Isometry3f(pose);

    if (codec == FrameCodec::kPointsZstd) {
        constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
        const std::size_t mask_bytes = organized ? (pixels + 7) / 8 : 0;
        std::size_t valid = pixels;
        if (organized) {
            valid = 0;
            for (std::size_t i = 0; i < pixels; ++i) valid += (raw[i / 8] >> (i % 8)) & 1u;
        }
        if (raw.size() != mask_bytes + 12 * valid) {
            Malformed("point payload holds " + std::to_string(raw.size()) + " bytes for " +
                      std::to_string(valid) + " points, got a mismatch");
        }
        frame.points.assign(pixels, Eigen::Vector3f::Constant(kNaN));
        const std::uint8_t* xyz = raw.data() + mask_bytes;
        for (std::size_t i = 0; i < pixels; ++i) {
            if (organized && !((raw[i / 8] >> (i % 8)) & 1u)) continue;
            std::memcpy(frame.points[i].data(), xyz, 12);
            xyz += 12;
        }
        return decoded;
    }
    frame.intrinsics.Validate();
    if (!(h.quant_step >= 1.0f && h.quant_step <= 1000.0f)) {
        Malformed("quant_step outside [1, 1000], got " + std::to_string(h.quant_step));
    }
    DepthImage depth;
    depth.width = frame.width;
    depth.height = frame.height;
    depth.depth_mm.resize(pixels);
    const std::uint16_t* in = reinterpret_cast<const std::uint16_t*>(raw.data());
    // Quantised depths are restored in float: code × step can exceed 16 bits of mm.
    std::vector<float> z(pixels);
    for (std::size_t v = 0; v < h.height; ++v) {
        std::uint16_t value = 0;
        for (std::size_t u = 0; u < h.width; ++u) {
            const std::size_t i = v * h.width + u;
            value = static_cast<std::uint16_t>(value + in[i]);
            depth.depth_mm[i] = value;
            z[i] = value * h.quant_step;
        }
    }
    if (codec == FrameCodec::kDepthZstd) {
        Frame projected = BackProject(depth, frame.intrinsics);
        frame.points = std::move(projected.points);
        return decoded;
    }
    // Same arithmetic as BackProject, on the restored float depth.
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    const float inverse_fx = static_cast<float>(1.0 / frame.intrinsics.fx);
    const float inverse_fy = static_cast<float>(1.0 / frame.intrinsics.fy);
    frame.points.resize(pixels);
    for (int v = 0; v < frame.height; ++v) {
        const float ray_y = (float(v) - float(frame.intrinsics.cy)) * inverse_fy;
        for (int u = 0; u < frame.width; ++u) {
            const std::size_t i = std::size_t(v) * frame.width + u;
            if (depth.depth_mm[i] == 0) {
                frame.points[i] = Eigen::Vector3f::Constant(kNaN);
                continue;
            }
            const float ray_x = (float(u) - float(frame.intrinsics.cx)) * inverse_fx;
            frame.points[i] = Eigen::Vector3f(ray_x * z[i], ray_y * z[i], z[i]);
        }
    }
    return decoded;
}

std::string FrameCodecName(FrameCodec codec) {
    switch (codec) {
        case FrameCodec::kPointsZstd: return "points-zstd";
        case FrameCodec::kDepthZstd: return "depth-zstd";
        case FrameCodec::kDepthQuantizedZstd: return "depth-quantized-zstd";
    }
    return "unknown";
}

FrameCodec ParseFrameCodec(const std::string& name) {
    for (FrameCodec codec : {FrameCodec::kPointsZstd, FrameCodec::kDepthZstd,
                             FrameCodec::kDepthQuantizedZstd}) {
        if (FrameCodecName(codec) == name) return codec;
    }
    throw ConfigError(std::string(kWhere) +
                      "unknown codec (points-zstd, depth-zstd, depth-quantized-zstd), got \"" +
                      name + "\"");
}

}  // namespace pipewall
