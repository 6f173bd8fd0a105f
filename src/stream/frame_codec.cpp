#include "pipewall/stream/frame_codec.h"

#include <zlib.h>
#include <zstd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "pipewall/error.h"
#include "stream/detail/depth_code.h"

namespace pipewall {

namespace {

constexpr std::uint32_t kMagic = 0x31465750;  // "PWF1"
constexpr std::uint8_t kVersion = 2;  // 2: depth payload as zigzag byte planes
constexpr std::uint8_t kFlagOrganized = 1;
constexpr std::uint8_t kFlagLast = 2;
constexpr std::uint8_t kFlagReduced = 4;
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
static_assert(kHeaderSize == kFrameMessageHeaderBytes);

[[noreturn]] void Malformed(const std::string& what) { throw IoError(kWhere + what); }

// The header of a message, its magic and version checked.
Header ReadHeader(const std::uint8_t* data, std::size_t size) {
    if (data == nullptr || size < kHeaderSize) {
        Malformed("message shorter than the header, got " + std::to_string(size) + " bytes");
    }
    Header h;
    Reader reader(data);
    VisitHeader(reader, h);
    if (h.magic != kMagic) Malformed("bad magic, got " + std::to_string(h.magic));
    if (h.version != kVersion) Malformed("unknown version, got " + std::to_string(h.version));
    return h;
}

std::uint32_t Crc(const std::uint8_t* data, std::size_t size) {
    return static_cast<std::uint32_t>(crc32(0L, data, static_cast<uInt>(size)));
}

// Per-thread zstd contexts and scratch buffers: a stream codes frame after frame, and fresh
// megabyte buffers would cost a page fault per 4 KiB every time.
struct Scratch {
    ZSTD_CCtx* compress = ZSTD_createCCtx();
    ZSTD_DCtx* decompress = ZSTD_createDCtx();
    std::vector<std::uint8_t> raw;        // payload before compression / after decompression
    std::vector<std::uint16_t> quantise;  // code of every 16-bit depth for quantise_step
    double quantise_step = 0.0;
    Scratch() = default;
    Scratch(const Scratch&) = delete;
    Scratch& operator=(const Scratch&) = delete;
    ~Scratch() {
        ZSTD_freeCCtx(compress);
        ZSTD_freeDCtx(decompress);
    }
};

Scratch& ThreadScratch() {
    thread_local Scratch scratch;
    return scratch;
}

// 0 stays "invalid": a tiny depth quantises to code 1.
std::uint16_t QuantiseDepth(double z, double step) {
    return static_cast<std::uint16_t>(std::max(1L, std::lround(z / step)));
}

// The depth payload of the codes code(i) of a depth image: each code minus its left neighbour
// (0 before a row), as a 16-bit difference, zigzag-coded (0, -1, 1, -2 ... -> 0, 1, 2, 3 ...),
// low bytes of all pixels then high bytes. Sensor noise makes the low bytes nearly random, but
// the high bytes of small differences are almost all 0, so zstd shrinks the planes more and
// faster than the interleaved 16-bit values (235 vs 296 KB, 1.0 vs 2.8 ms on a synthetic VGA
// frame).
template <class Code>
void FillDepthPayload(int width, int height, std::vector<std::uint8_t>& out, Code code) {
    const std::size_t pixels = std::size_t(width) * height;
    out.resize(2 * pixels);
    std::uint8_t* low = out.data();
    std::uint8_t* high = out.data() + pixels;
    // The codes of a row first, so that the difference loop has no carried dependency and
    // vectorises.
    std::vector<std::uint16_t> codes(std::size_t(width) + 1, 0);
    for (int v = 0; v < height; ++v) {
        const std::size_t row = std::size_t(v) * width;
        for (int u = 0; u < width; ++u) codes[u + 1] = code(row + u);
        for (int u = 0; u < width; ++u) {
            const auto difference = static_cast<std::uint16_t>(codes[u + 1] - codes[u]);
            const unsigned sign = (difference & 0x8000u) ? 0xFFFFu : 0u;
            const auto zigzag = static_cast<std::uint16_t>((unsigned(difference) << 1) ^ sign);
            low[row + u] = static_cast<std::uint8_t>(zigzag);
            high[row + u] = static_cast<std::uint8_t>(zigzag >> 8);
        }
    }
}

void CheckSize(int width, int height, std::size_t pixels) {
    if (width < 0 || height < 0 ||
        std::uint64_t(width) * std::uint64_t(height) > kMaxPixels ||
        pixels != std::size_t(width) * std::size_t(height)) {
        throw InputError(std::string(kWhere) + "frame size does not match its points, got " +
                         std::to_string(width) + " x " + std::to_string(height) + " for " +
                         std::to_string(pixels) + " points");
    }
}

void CheckOrganized(const CodecParams& params, const Frame& frame) {
    if (params.codec != FrameCodec::kPointsZstd && !frame.organized) {
        throw InputError(std::string(kWhere) + FrameCodecName(params.codec) +
                         " needs an organized frame, got " + std::to_string(frame.points.size()) +
                         " unorganized points");
    }
}

// Compresses `raw` behind the header made of `frame`'s fields into `message`.
void Compress(const void* raw, std::size_t raw_size, const Frame& frame, bool organized,
              int width, int height, const CodecParams& params, const SenderStamp& stamp,
              std::chrono::steady_clock::time_point start, std::vector<std::uint8_t>& message) {
    Scratch& scratch = ThreadScratch();
    message.resize(kHeaderSize + ZSTD_compressBound(raw_size));
    const std::size_t compressed =
        ZSTD_compressCCtx(scratch.compress, message.data() + kHeaderSize,
                          message.size() - kHeaderSize, raw, raw_size, params.zstd_level);
    if (ZSTD_isError(compressed)) {
        throw IoError(std::string(kWhere) + "zstd compression failed, got " +
                      ZSTD_getErrorName(compressed));
    }
    message.resize(kHeaderSize + compressed);

    Header h;
    h.codec = static_cast<std::uint8_t>(params.codec);
    h.flags = (organized ? kFlagOrganized : 0) | (stamp.last ? kFlagLast : 0) |
              (stamp.reduced ? kFlagReduced : 0);
    h.camera_id = frame.camera_id;
    h.width = static_cast<std::uint32_t>(width);
    h.height = static_cast<std::uint32_t>(height);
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
    h.quant_step = static_cast<float>(
        params.codec == FrameCodec::kDepthQuantizedZstd ? params.quant_step : 1.0);
    h.raw_size = static_cast<std::uint32_t>(raw_size);
    h.payload_size = static_cast<std::uint32_t>(compressed);
    h.crc = Crc(message.data() + kHeaderSize, compressed);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    h.encode_us = static_cast<std::uint32_t>(std::lround(seconds * 1e6));
    Writer writer(message.data());
    PutAdapter put{writer};
    VisitHeader(put, h);
}

void PointsPayload(const Frame& frame, std::vector<std::uint8_t>& raw) {
    const std::size_t valid = frame.CountValid();
    const std::size_t mask_bytes = frame.organized ? (frame.points.size() + 7) / 8 : 0;
    raw.assign(mask_bytes + valid * 12, 0);
    std::uint8_t* xyz = raw.data() + mask_bytes;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        const Eigen::Vector3f& p = frame.points[i];
        if (!p.allFinite()) continue;
        if (frame.organized) raw[i / 8] |= std::uint8_t(1u << (i % 8));
        std::memcpy(xyz, p.data(), 12);
        xyz += 12;
    }
}

// A message whose header and payload passed every check that guards a read of the payload.
struct CheckedMessage {
    Header h;
    FrameCodec codec{};
    bool organized = false;
    std::uint64_t pixels = 0;
    std::uint64_t mask_size = 0;            // validity mask ahead of organized points, else 0
    const std::uint8_t* payload = nullptr;  // h.payload_size zstd bytes, CRC checked
};

FrameCodec CheckCodec(const Header& h) {
    const auto codec = static_cast<FrameCodec>(h.codec);
    if (codec != FrameCodec::kPointsZstd && codec != FrameCodec::kDepthZstd &&
        codec != FrameCodec::kDepthQuantizedZstd) {
        Malformed("unknown codec, got " + std::to_string(h.codec));
    }
    return codec;
}

void CheckFrameSize(const Header& h, FrameCodec codec, bool organized, std::uint64_t pixels) {
    // Each side bounded too: 0 x 2^32 has no pixels but 2^32 rows to walk (found by fuzzing).
    if (pixels > kMaxPixels || h.width > kMaxPixels || h.height > kMaxPixels ||
        (!organized && h.height != 1 && pixels != 0) ||
        (codec != FrameCodec::kPointsZstd && !organized)) {
        Malformed("inconsistent frame size, got " + std::to_string(h.width) + " x " +
                  std::to_string(h.height));
    }
}

// The payload behind the header, once its size and CRC match the header's.
const std::uint8_t* CheckPayload(const std::uint8_t* data, std::size_t size, const Header& h) {
    if (std::uint64_t(h.payload_size) != size - kHeaderSize) {
        Malformed("payload size " + std::to_string(h.payload_size) + " does not match, got " +
                  std::to_string(size - kHeaderSize) + " bytes");
    }
    const std::uint8_t* payload = data + kHeaderSize;
    if (Crc(payload, h.payload_size) != h.crc) Malformed("CRC mismatch, got a corrupted payload");
    return payload;
}

// Checks the decompressed size the header announces; returns the size of the validity mask.
std::uint64_t CheckRawSize(const Header& h, FrameCodec codec, bool organized,
                           std::uint64_t pixels) {
    const std::uint64_t expected_raw = codec == FrameCodec::kPointsZstd
                                           ? (organized ? (pixels + 7) / 8 : 0) +
                                                 12 * pixels  // upper bound for organized frames
                                           : 2 * pixels;
    // An organized point payload is the validity mask, then 12 bytes a valid point: the mask is
    // read before the points are counted, so it must be there in full.
    const bool points = codec == FrameCodec::kPointsZstd;
    const std::uint64_t mask_size = organized && points ? (pixels + 7) / 8 : 0;
    if (h.raw_size > expected_raw ||
        (points && (h.raw_size < mask_size || (h.raw_size - mask_size) % 12 != 0)) ||
        (!points && h.raw_size != expected_raw) ||
        (points && !organized && h.raw_size != expected_raw)) {
        Malformed("raw size " + std::to_string(h.raw_size) + " impossible for the frame, got " +
                  std::to_string(h.width) + " x " + std::to_string(h.height));
    }
    return mask_size;
}

CheckedMessage CheckMessage(const std::uint8_t* data, std::size_t size) {
    const Header h = ReadHeader(data, size);
    const FrameCodec codec = CheckCodec(h);
    const bool organized = (h.flags & kFlagOrganized) != 0;
    const std::uint64_t pixels = std::uint64_t(h.width) * h.height;
    CheckFrameSize(h, codec, organized, pixels);
    const std::uint8_t* payload = CheckPayload(data, size, h);
    const std::uint64_t mask_size = CheckRawSize(h, codec, organized, pixels);
    return {h, codec, organized, pixels, mask_size, payload};
}

// Everything of `decoded` that comes from the header alone.
void CopyHeaderFields(const CheckedMessage& message, std::size_t size, DecodedFrame& decoded) {
    const Header& h = message.h;
    decoded.codec = message.codec;
    decoded.message_bytes = size;
    decoded.encode_us = h.encode_us;
    decoded.stamp.frames_attempted = h.frames_attempted;
    decoded.stamp.filter_us = h.filter_us;
    decoded.stamp.last = (h.flags & kFlagLast) != 0;
    decoded.stamp.reduced = (h.flags & kFlagReduced) != 0;
    Frame& frame = decoded.frame;
    frame.camera_id = h.camera_id;
    frame.sequence = h.sequence;
    frame.capture_ns = h.capture_ns;
    frame.width = static_cast<int>(h.width);
    frame.height = static_cast<int>(h.height);
    frame.organized = message.organized;
    frame.intrinsics = CameraIntrinsics{h.intrinsics[0], h.intrinsics[1], h.intrinsics[2],
                                        h.intrinsics[3]};
    Eigen::Matrix4f pose = Eigen::Matrix4f::Identity();
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 4; ++c) pose(r, c) = h.pose[r * 4 + c];
    }
    if (!pose.allFinite()) Malformed("pose is not finite, got NaN or infinity");
    frame.pose = Eigen::Isometry3f(pose);
}

// Decompresses the whole payload into exactly `out_size` bytes at `out`.
void Decompress(ZSTD_DCtx* context, const CheckedMessage& message, void* out,
                std::size_t out_size) {
    const std::size_t got = ZSTD_decompressDCtx(context, out, out_size, message.payload,
                                                message.h.payload_size);
    if (ZSTD_isError(got) || got != out_size) {
        Malformed(std::string("zstd payload does not decode to ") + std::to_string(out_size) +
                  " bytes, got " +
                  (ZSTD_isError(got) ? ZSTD_getErrorName(got) : std::to_string(got)));
    }
}

// frame.points of a kPointsZstd payload; NaN where an organized frame's mask bit is 0.
void DecodePointsPayload(const CheckedMessage& message, Scratch& scratch, DecodedFrame& decoded) {
    const bool organized = message.organized;
    const std::uint64_t pixels = message.pixels;
    const std::uint64_t mask_size = message.mask_size;
    Frame& frame = decoded.frame;
    decoded.depth = DepthImage{};
    decoded.depth_step = 1.0f;
    std::vector<std::uint8_t>& raw = scratch.raw;
    raw.resize(message.h.raw_size);
    Decompress(scratch.decompress, message, raw.data(), raw.size());
    constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
    std::size_t valid = pixels;
    if (organized) {
        valid = 0;
        for (std::size_t i = 0; i < pixels; ++i) valid += (raw[i / 8] >> (i % 8)) & 1u;
    }
    if (raw.size() != mask_size + 12 * valid) {
        Malformed("point payload holds " + std::to_string(raw.size()) + " bytes for " +
                  std::to_string(valid) + " points, got a mismatch");
    }
    decoded.valid_points = valid;
    frame.points.assign(pixels, Eigen::Vector3f::Constant(kNaN));
    const std::uint8_t* xyz = raw.data() + mask_size;
    for (std::size_t i = 0; i < pixels; ++i) {
        if (organized && !((raw[i / 8] >> (i % 8)) & 1u)) continue;
        std::memcpy(frame.points[i].data(), xyz, 12);
        xyz += 12;
        // The encoder sends finite points only; valid_points must count what a merger writes.
        if (!frame.points[i].allFinite()) Malformed("point payload holds a NaN or infinity");
    }
}

// A depth payload back-projects only with usable intrinsics and step.
void CheckDepthHeader(const CameraIntrinsics& intrinsics, float quant_step) {
    try {
        intrinsics.Validate();
    } catch (const ConfigError& e) {
        Malformed(std::string("invalid intrinsics, got ") + e.what());
    }
    if (!(quant_step >= 1.0f && quant_step <= 1000.0f)) {
        Malformed("quant_step outside [1, 1000], got " + std::to_string(quant_step));
    }
}

// decoded.depth of a depth payload (undoing FillDepthPayload), and frame.points if asked for.
void DecodeDepthPayload(const CheckedMessage& message, Scratch& scratch, bool back_project,
                        DecodedFrame& decoded) {
    const Header& h = message.h;
    const std::uint64_t pixels = message.pixels;
    Frame& frame = decoded.frame;
    CheckDepthHeader(frame.intrinsics, h.quant_step);
    DepthImage& depth = decoded.depth;
    depth.width = frame.width;
    depth.height = frame.height;
    depth.depth_mm.resize(pixels);
    scratch.raw.resize(2 * pixels);
    Decompress(scratch.decompress, message, scratch.raw.data(), scratch.raw.size());
    const std::uint8_t* low = scratch.raw.data();
    const std::uint8_t* high = low + pixels;
    std::size_t valid = 0;
    for (std::size_t v = 0; v < h.height; ++v) {
        const std::size_t row = v * h.width;
        std::uint16_t value = 0;
        for (std::size_t u = 0; u < h.width; ++u) {
            const unsigned zigzag = low[row + u] | unsigned(high[row + u]) << 8;
            value = static_cast<std::uint16_t>(value + ((zigzag >> 1) ^ (0u - (zigzag & 1u))));
            depth.depth_mm[row + u] = value;
            valid += value != 0;
        }
    }
    decoded.depth_step = h.quant_step;
    decoded.valid_points = valid;
    if (back_project) {
        frame.points = BackProject(depth, frame.intrinsics, h.quant_step).points;
    } else {
        frame.points.clear();
    }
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

void EncodeFrame(const Frame& frame, const CodecParams& params, const SenderStamp& stamp,
                 std::vector<std::uint8_t>& message) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    CheckOrganized(params, frame);
    CheckSize(frame.width, frame.height, frame.points.size());
    Scratch& scratch = ThreadScratch();
    if (params.codec == FrameCodec::kPointsZstd) {
        PointsPayload(frame, scratch.raw);
        Compress(scratch.raw.data(), scratch.raw.size(), frame, frame.organized, frame.width,
                 frame.height, params, stamp, start, message);
        return;
    }
    const bool quantised = params.codec == FrameCodec::kDepthQuantizedZstd;
    const std::vector<Eigen::Vector3f>& points = frame.points;
    // The codes of ToDepthImage; the quantised codec rounds the float depth once, to its step.
    FillDepthPayload(frame.width, frame.height, scratch.raw, [&](std::size_t i) -> std::uint16_t {
        const std::uint16_t code = detail::DepthCodeOf(points[i]);
        return quantised && code != 0 ? QuantiseDepth(points[i].z(), params.quant_step) : code;
    });
    Compress(scratch.raw.data(), scratch.raw.size(), frame, true, frame.width,
             frame.height, params, stamp, start, message);
}

std::vector<std::uint8_t> EncodeFrame(const Frame& frame, const CodecParams& params,
                                      const SenderStamp& stamp) {
    std::vector<std::uint8_t> message;
    EncodeFrame(frame, params, stamp, message);
    return message;
}

void EncodeDepthFrame(const DepthImage& depth, const Frame& header, const CodecParams& params,
                      const SenderStamp& stamp, std::vector<std::uint8_t>& message) {
    const auto start = std::chrono::steady_clock::now();
    params.Validate();
    CheckSize(depth.width, depth.height, depth.depth_mm.size());
    if (params.codec == FrameCodec::kPointsZstd) {
        Frame frame = BackProject(depth, header.intrinsics);
        frame.camera_id = header.camera_id;
        frame.sequence = header.sequence;
        frame.capture_ns = header.capture_ns;
        frame.pose = header.pose;
        EncodeFrame(frame, params, stamp, message);
        return;
    }
    Scratch& scratch = ThreadScratch();
    const std::uint16_t* mm = depth.depth_mm.data();
    if (params.codec == FrameCodec::kDepthZstd) {
        FillDepthPayload(depth.width, depth.height, scratch.raw,
                         [&](std::size_t i) { return mm[i]; });
    } else {
        // 65536 divisions once per step instead of one per pixel.
        if (scratch.quantise_step != params.quant_step) {
            scratch.quantise.resize(65536);
            scratch.quantise[0] = 0;
            for (std::size_t d = 1; d < 65536; ++d) {
                scratch.quantise[d] = QuantiseDepth(double(d), params.quant_step);
            }
            scratch.quantise_step = params.quant_step;
        }
        const std::uint16_t* code = scratch.quantise.data();
        FillDepthPayload(depth.width, depth.height, scratch.raw,
                         [&](std::size_t i) { return code[mm[i]]; });
    }
    Compress(scratch.raw.data(), scratch.raw.size(), header, true, depth.width,
             depth.height, params, stamp, start, message);
}

DecodedFrame DecodeFrame(const std::uint8_t* data, std::size_t size) {
    DecodedFrame decoded;
    DecodeFrame(data, size, decoded, true);
    return decoded;
}

void DecodeFrame(const std::uint8_t* data, std::size_t size, DecodedFrame& decoded,
                 bool back_project) {
    const CheckedMessage message = CheckMessage(data, size);
    CopyHeaderFields(message, size, decoded);
    Scratch& scratch = ThreadScratch();
    if (message.codec == FrameCodec::kPointsZstd) {
        DecodePointsPayload(message, scratch, decoded);
    } else {
        DecodeDepthPayload(message, scratch, back_project, decoded);
    }
}

FrameMessageId PeekFrameMessage(const std::uint8_t* data, std::size_t size) {
    const Header h = ReadHeader(data, size);
    return {h.camera_id, h.sequence, h.capture_ns, kHeaderSize + std::size_t(h.payload_size)};
}

void RestampFrameMessage(std::vector<std::uint8_t>& message, std::uint64_t sequence,
                         std::int64_t capture_ns, bool last) {
    Header h = ReadHeader(message.data(), message.size());
    h.sequence = sequence;
    h.capture_ns = capture_ns;
    h.flags = static_cast<std::uint8_t>((h.flags & ~kFlagLast) | (last ? kFlagLast : 0));
    Writer writer(message.data());
    PutAdapter put{writer};
    VisitHeader(put, h);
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
