// ReadDepthImage (declared in pipewall/stream/frame.h): 16-bit greyscale PNG through libpng, TIFF
// through libtiff, told apart by their signatures.
#include <png.h>
#include <tiffio.h>

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/memory_limit.h"
#include "pipewall/stream/frame.h"

namespace pipewall {
namespace {

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

// The header's size checked against the memory limit before its pixels are allocated: a damaged
// or hostile file can state any size.
void CheckSize(const std::string& path, std::uint64_t width, std::uint64_t height) {
    const double bytes = double(width) * double(height) * sizeof(std::uint16_t);
    const double limit = MemoryLimitBytes(std::numeric_limits<double>::quiet_NaN());
    if (width == 0 || height == 0 || width > std::uint64_t(std::numeric_limits<int>::max()) ||
        height > std::uint64_t(std::numeric_limits<int>::max()) || bytes > limit) {
        throw IoError(path + ": a depth image of " + std::to_string(width) + " x " +
                      std::to_string(height) + " pixels is not one within the memory limit of " +
                      FormatGib(limit));
    }
}

void CheckSamples(const std::string& path, unsigned channels, unsigned bits, bool unsigned_int) {
    if (channels != 1) {
        throw IoError(path + ": a depth image needs 1 channel, got " + std::to_string(channels));
    }
    if (bits != 16 || !unsigned_int) {
        throw IoError(path + ": a depth image needs 16-bit unsigned samples, got " +
                      std::to_string(bits) + "-bit " + (unsigned_int ? "unsigned" : "other") +
                      " samples");
    }
}

// libpng reports a fatal error by a longjmp back to its caller's setjmp; the message is kept for
// the IoError thrown there.
void OnPngError(png_structp png, png_const_charp message) {
    *static_cast<std::string*>(png_get_error_ptr(png)) = message;
    png_longjmp(png, 1);
}

void OnPngWarning(png_structp, png_const_charp) {}

// Owns libpng's state and the file; made before setjmp, so that no destructor lies between the
// setjmp and a longjmp to it.
struct PngReader {
    std::FILE* file = nullptr;
    png_structp png = nullptr;
    png_infop info = nullptr;
    std::string error;

    ~PngReader() {
        png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
        if (file) std::fclose(file);
    }
};

DepthImage ReadPng(const std::string& path) {
    PngReader reader;
    DepthImage depth;
    std::vector<png_bytep> rows;
    reader.file = std::fopen(path.c_str(), "rb");
    if (!reader.file) {
        throw IoError(path + ": cannot open depth image, got " + std::strerror(errno));
    }
    reader.png =
        png_create_read_struct(PNG_LIBPNG_VER_STRING, &reader.error, OnPngError, OnPngWarning);
    if (reader.png) reader.info = png_create_info_struct(reader.png);
    if (!reader.info) throw IoError(path + ": cannot read depth image, got out of memory");
    if (setjmp(png_jmpbuf(reader.png))) {
        throw IoError(path + ": cannot read depth image, got " + reader.error);
    }
    png_init_io(reader.png, reader.file);
    png_read_info(reader.png, reader.info);
    const png_uint_32 width = png_get_image_width(reader.png, reader.info);
    const png_uint_32 height = png_get_image_height(reader.png, reader.info);
    const int color_type = png_get_color_type(reader.png, reader.info);
    // A palette's entries are colours: three channels, as any reader expands them.
    const unsigned channels = color_type == PNG_COLOR_TYPE_PALETTE
                                  ? 3u
                                  : unsigned(png_get_channels(reader.png, reader.info));
    CheckSamples(path, channels, png_get_bit_depth(reader.png, reader.info), true);
    CheckSize(path, width, height);
    png_set_swap(reader.png);  // PNG's 16-bit samples are big-endian
    png_set_interlace_handling(reader.png);
    png_read_update_info(reader.png, reader.info);
    depth.width = static_cast<int>(width);
    depth.height = static_cast<int>(height);
    depth.depth_mm.resize(std::size_t(width) * height);
    rows.resize(height);
    for (png_uint_32 v = 0; v < height; ++v) {
        rows[v] = reinterpret_cast<png_bytep>(depth.depth_mm.data() + std::size_t(v) * width);
    }
    png_read_image(reader.png, rows.data());
    png_read_end(reader.png, nullptr);
    return depth;
}

int OnTiffError(TIFF*, void* user_data, const char* module, const char* format, va_list args) {
    char message[512];
    std::vsnprintf(message, sizeof message, format, args);
    auto& error = *static_cast<std::string*>(user_data);
    if (error.empty()) error = std::string(module ? module : "libtiff") + ": " + message;
    return 1;  // handled: libtiff's global handler would print it to stderr
}

// Real depth TIFFs carry tags libtiff does not know, each a warning on stderr otherwise.
int OnTiffWarning(TIFF*, void*, const char*, const char*, va_list) { return 1; }

struct TiffFile {
    TIFF* tiff = nullptr;
    ~TiffFile() {
        if (tiff) TIFFClose(tiff);
    }
};

DepthImage ReadTiff(const std::string& path) {
    std::string error;
    TIFFOpenOptions* options = TIFFOpenOptionsAlloc();
    TIFFOpenOptionsSetErrorHandlerExtR(options, OnTiffError, &error);
    TIFFOpenOptionsSetWarningHandlerExtR(options, OnTiffWarning, nullptr);
    TiffFile file;
    file.tiff = TIFFOpenExt(path.c_str(), "r", options);
    TIFFOpenOptionsFree(options);
    if (!file.tiff) throw IoError(path + ": cannot open depth image, got " + error);
    TIFF* tiff = file.tiff;
    std::uint32_t width = 0, height = 0;
    std::uint16_t channels = 1, bits = 1, format = SAMPLEFORMAT_UINT;
    TIFFGetField(tiff, TIFFTAG_IMAGEWIDTH, &width);
    TIFFGetField(tiff, TIFFTAG_IMAGELENGTH, &height);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLESPERPIXEL, &channels);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_BITSPERSAMPLE, &bits);
    TIFFGetFieldDefaulted(tiff, TIFFTAG_SAMPLEFORMAT, &format);
    CheckSamples(path, channels, bits, format == SAMPLEFORMAT_UINT);
    CheckSize(path, width, height);
    DepthImage depth;
    depth.width = static_cast<int>(width);
    depth.height = static_cast<int>(height);
    depth.depth_mm.resize(std::size_t(width) * height);
    const auto fail = [&] {
        throw IoError(path + ": cannot read depth image, got " +
                      (error.empty() ? std::string("a damaged TIFF") : error));
    };
    if (!TIFFIsTiled(tiff)) {
        for (std::uint32_t v = 0; v < height; ++v) {
            if (TIFFReadScanline(tiff, depth.depth_mm.data() + std::size_t(v) * width, v) < 0) {
                fail();
            }
        }
        return depth;
    }
    std::uint32_t tile_width = 0, tile_height = 0;
    TIFFGetField(tiff, TIFFTAG_TILEWIDTH, &tile_width);
    TIFFGetField(tiff, TIFFTAG_TILELENGTH, &tile_height);
    const tmsize_t tile_bytes = TIFFTileSize(tiff);
    if (tile_width == 0 || tile_height == 0 ||
        tile_bytes < tmsize_t(std::uint64_t(tile_width) * tile_height * sizeof(std::uint16_t))) {
        fail();
    }
    std::vector<std::uint16_t> tile(std::size_t(tile_bytes) / sizeof(std::uint16_t));
    for (std::uint32_t y = 0; y < height; y += tile_height) {
        for (std::uint32_t x = 0; x < width; x += tile_width) {
            if (TIFFReadTile(tiff, tile.data(), x, y, 0, 0) < 0) fail();
            for (std::uint32_t v = y; v < std::min(height, y + tile_height); ++v) {
                const std::uint16_t* from = tile.data() + std::size_t(v - y) * tile_width;
                std::copy(from, from + std::min(tile_width, width - x),
                          depth.depth_mm.data() + std::size_t(v) * width + x);
            }
        }
    }
    return depth;
}

}  // namespace

DepthImage ReadDepthImage(const std::string& path) {
    std::ifstream probe(path, std::ios::binary);
    if (!probe) throw IoError(path + ": cannot open depth image, got " + std::strerror(errno));
    unsigned char magic[8] = {};
    probe.read(reinterpret_cast<char*>(magic), sizeof magic);
    probe.close();
    if (std::memcmp(magic, kPngSignature, sizeof kPngSignature) == 0) return ReadPng(path);
    const bool tiff =
        (magic[0] == 'I' && magic[1] == 'I' && (magic[2] == 42 || magic[2] == 43) &&
         magic[3] == 0) ||
        (magic[0] == 'M' && magic[1] == 'M' && magic[2] == 0 && (magic[3] == 42 || magic[3] == 43));
    if (tiff) return ReadTiff(path);
    throw IoError(path + ": cannot open depth image, got neither a PNG nor a TIFF file");
}

}  // namespace pipewall
