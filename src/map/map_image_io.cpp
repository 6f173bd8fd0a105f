#include "pipewall/map/map_image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <utility>
#include <functional>

#include "core/format.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/memory_limit.h"
#include "pipewall/plot/map_figure.h"

namespace pipewall {
namespace {

constexpr const char* kPrefix = "pipewall:";
// Keys that describe the grid; they are never taken from or returned as free-form metadata.
constexpr const char* kGridKeys[] = {"x_start", "dx", "n_theta"};

bool IsGridKey(const std::string& key) {
    return std::find(std::begin(kGridKeys), std::end(kGridKeys), key) != std::end(kGridKeys);
}

// OpenImageIO's message for a failure: the reader's or writer's own when it has one, else the
// global one.
std::string OiioError(const std::string& specific) {
    std::string message = specific.empty() ? OIIO::geterror() : specific;
    if (message.empty()) message = "unknown OpenImageIO error";
    return message;
}

// 17 digits round-trip every double exactly, which a float attribute would not.
std::string ExactString(double value) { return detail::FormatNumber(value, 17); }

struct Channel {
    std::string name;
    std::function<float(std::size_t)> value;
};

std::vector<Channel> ChannelsOf(const ThicknessMap& map) {
    std::vector<Channel> channels;
    channels.push_back({"thickness", [&](std::size_t p) { return map.thickness[p]; }});
    if (!map.inner_radius.empty()) {
        channels.push_back({"inner_radius", [&](std::size_t p) { return map.inner_radius[p]; }});
    }
    if (!map.outer_radius.empty()) {
        channels.push_back({"outer_radius", [&](std::size_t p) { return map.outer_radius[p]; }});
    }
    if (!map.filled.empty()) {
        channels.push_back({"filled", [&](std::size_t p) { return float(map.filled[p]); }});
    }
    if (!map.hole_mask.empty()) {
        channels.push_back({"hole_mask", [&](std::size_t p) { return float(map.hole_mask[p]); }});
    }
    if (!map.normal_thickness.empty()) {
        channels.push_back(
            {"normal_thickness", [&](std::size_t p) { return map.normal_thickness[p]; }});
    }
    if (!map.sigma.empty()) {
        channels.push_back({"sigma", [&](std::size_t p) { return map.sigma[p]; }});
    }
    if (!map.provenance.empty()) {
        channels.push_back({"provenance", [&](std::size_t p) { return float(map.provenance[p]); }});
    }
    return channels;
}

void CheckWritable(const std::string& path, const ThicknessMap& map) {
    try {
        ValidateGrid(map.grid, path);
    } catch (const ConfigError& e) {
        throw InputError(e.what());
    }
    const std::size_t n = map.grid.size();
    const auto check = [&](std::size_t size, const char* layer, bool optional) {
        if ((optional && size == 0) || size == n) return;
        throw InputError(path + ": layer " + layer + " must have n_x * n_theta = " +
                         std::to_string(n) + " values, got " + std::to_string(size));
    };
    check(map.thickness.size(), "thickness", false);
    check(map.inner_radius.size(), "inner_radius", true);
    check(map.outer_radius.size(), "outer_radius", true);
    check(map.filled.size(), "filled", true);
    check(map.hole_mask.size(), "hole_mask", true);
    check(map.normal_thickness.size(), "normal_thickness", true);
    check(map.sigma.size(), "sigma", true);
    check(map.provenance.size(), "provenance", true);
    for (std::size_t p = 0; p < map.provenance.size(); ++p) {
        if (map.provenance[p] > static_cast<std::uint8_t>(PixelSource::kOutsideCoverage)) {
            throw InputError(path + ": layer provenance holds " + std::to_string(map.provenance[p]) +
                             " at pixel " + std::to_string(p) + ", expected a code 0-3");
        }
    }
    for (const auto& [key, value] : map.metadata) {
        if (IsGridKey(key)) {
            throw InputError(path + ": metadata key '" + key + "' is reserved for the grid");
        }
        if (key == "units" && value != "mm") {
            throw InputError(path + ": maps are in millimetres, got metadata units '" + value +
                             "'");
        }
    }
}

void WriteExr(const std::string& file, const std::string& path, const ThicknessMap& map) {
    const std::vector<Channel> channels = ChannelsOf(map);
    const int nch = static_cast<int>(channels.size());
    OIIO::ImageSpec spec(map.grid.n_theta, map.grid.n_x, nch, OIIO::TypeDesc::FLOAT);
    spec.channelnames.clear();
    for (const Channel& c : channels) spec.channelnames.push_back(c.name);
    spec.alpha_channel = -1;
    spec.z_channel = -1;
    // PIZ, lossless like ZIP, for the noisy float layers of a map: on a 2880 x 333 map of 7
    // layers 12.9 MB in 0.26 s, against ZIP's 15.1 MB in 0.34 s (RLE: 21.3 MB in 0.06 s), and
    // read back in 0.35 s against 0.40.
    spec.attribute("compression", "piz");
    for (const auto& [key, value] : map.metadata) spec.attribute(kPrefix + key, value);
    spec.attribute(std::string(kPrefix) + "units", "mm");
    spec.attribute(std::string(kPrefix) + "x_start", ExactString(map.grid.x_start));
    spec.attribute(std::string(kPrefix) + "dx", ExactString(map.grid.dx));
    spec.attribute(std::string(kPrefix) + "n_theta", std::to_string(map.grid.n_theta));

    const std::size_t n = map.grid.size();
    std::vector<float> interleaved(n * nch);
    for (std::size_t p = 0; p < n; ++p) {
        for (int c = 0; c < nch; ++c) interleaved[p * nch + c] = channels[c].value(p);
    }
    auto out = OIIO::ImageOutput::create(file);
    if (!out) throw IoError(path + ": cannot create an EXR writer: " + OiioError(""));
    if (!out->open(file, spec))
        throw IoError(path + ": cannot open for writing: " + OiioError(out->geterror()));
    if (!out->write_image(OIIO::TypeDesc::FLOAT, interleaved.data())) {
        const std::string error = OiioError(out->geterror());
        out->close();
        throw IoError(path + ": cannot write EXR pixels: " + error);
    }
    if (!out->close())
        throw IoError(path + ": cannot finish EXR file: " + OiioError(out->geterror()));
}

std::string RequiredAttribute(const OIIO::ImageSpec& spec, const std::string& path,
                              const std::string& key) {
    const std::string value = spec.get_string_attribute(kPrefix + key, "");
    if (value.empty()) {
        throw IoError(path + ": not a pipewall map, missing header attribute " + kPrefix + key);
    }
    return value;
}

double ParseDouble(const std::string& text, const std::string& path, const std::string& key) {
    errno = 0;
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0' || errno == ERANGE) {
        throw IoError(path + ": header attribute " + kPrefix + key + " is not a number, got '" +
                      text + "'");
    }
    return value;
}

}  // namespace

MapPatch MapPatchOf(const MapGrid& grid, const std::vector<float>& values) {
    MapPatch patch;
    patch.x_start = grid.x_start;
    patch.dx = grid.dx;
    patch.dtheta = grid.dtheta();
    patch.rows = grid.n_x;
    patch.cols = grid.n_theta;
    patch.values = values;
    return patch;
}

void WriteThicknessExr(const std::string& path, const ThicknessMap& map) {
    CheckWritable(path, map);
    WriteFileAtomically(path,
                        [&](const std::string& temporary) { WriteExr(temporary, path, map); });
}

namespace {

// Entries of an EXR channel list: name\0, then 16 bytes (type, linear, reserved, x and y
// sampling); a lone \0 ends the list. At least 1, as the image's size is counted in channels.
double CountChannels(const std::string& channel_list, const std::string& path) {
    // OpenEXR reads the entries up to the lone \0 whatever the stated size, so a list that ends
    // elsewhere would shift every later attribute between this check and OpenEXR (fuzzing found a
    // data window hidden that way, 2.16 GB again).
    double channels = 0.0;
    std::size_t k = 0;
    while (k < channel_list.size() && channel_list[k] != '\0') {
        k = channel_list.find('\0', k);
        if (k == std::string::npos) break;
        k += 1 + 16;
        ++channels;
    }
    if (k + 1 != channel_list.size()) {
        throw IoError(path + ": EXR header attribute 'channels' states " +
                      std::to_string(channel_list.size()) + " bytes, but its channel list " +
                      (k < channel_list.size() ? "ends after byte " + std::to_string(k + 1)
                                               : std::string("has no end within them")));
    }
    return std::max(channels, 1.0);
}

// Debian's OpenEXR 3.1 allocates a string attribute at the size its header states before reading
// it: fuzzing found a 1 KB damaged map claiming 1.8 GB. Every attribute of the (first) header
// must fit in the file; a file too short for a header is left to the reader to refuse. OpenEXR
// also sizes its line buffers from the data window and the channel list as it opens the file
// (2.16 GB for another fuzzed map), so the image those describe must fit in the memory limit too.
void CheckExrHeaderSizes(const std::string& path, double memory_limit_gib) {
    std::error_code error;
    const std::uint64_t file_size = std::filesystem::file_size(path, error);
    std::ifstream in(path, std::ios::binary);
    char magic_and_version[8];
    if (error || !in.read(magic_and_version, sizeof magic_and_version)) return;
    std::optional<std::pair<long long, long long>> window;  // width, height
    double channels = 1.0;
    for (;;) {
        std::string name, type;
        if (!std::getline(in, name, '\0') || name.empty() || !std::getline(in, type, '\0')) break;
        std::int32_t size = 0;  // little-endian, as EXR is and as the hosts pipewall builds on
        if (!in.read(reinterpret_cast<char*>(&size), sizeof size)) return;
        const std::uint64_t at = static_cast<std::uint64_t>(in.tellg());
        if (size < 0 || static_cast<std::uint64_t>(size) > file_size - at) {
            throw IoError(path + ": EXR header attribute '" + name + "' claims " +
                          std::to_string(size) + " bytes, got a file of " +
                          std::to_string(file_size) + " bytes");
        }
        if (name == "dataWindow" && type == "box2i" && size == 16) {
            std::int32_t box[4];
            if (!in.read(reinterpret_cast<char*>(box), sizeof box)) return;
            window = {static_cast<long long>(box[2]) - box[0] + 1,
                      static_cast<long long>(box[3]) - box[1] + 1};
        } else if (name == "channels" && type == "chlist") {
            std::string channel_list(static_cast<std::size_t>(size), '\0');
            if (!in.read(channel_list.data(), size)) return;
            channels = CountChannels(channel_list, path);
        } else {
            in.seekg(size, std::ios::cur);
        }
    }
    if (!window) return;
    const auto [width, height] = *window;
    const double bytes = double(width) * double(height) * channels * sizeof(float);
    const double limit = MemoryLimitBytes(memory_limit_gib);
    if (width <= 0 || height <= 0 || bytes > limit) {
        throw IoError(path + ": the EXR header's data window is " + std::to_string(width) + " x " +
                      std::to_string(height) + " pixels of " + std::to_string(int(channels)) +
                      " channels, about " + FormatGib(bytes) +
                      ", not a map within the memory limit of " + FormatGib(limit));
    }
}

// The OpenEXR reader only: ImageInput::open would hand a file the EXR reader refuses to every
// other format's reader in turn.
OIIO::ImageInput::unique_ptr OpenExr(const std::string& path) {
    auto in = OIIO::ImageInput::create("openexr");
    if (!in) throw IoError(path + ": no OpenEXR reader: " + OiioError(""));
    OIIO::ImageSpec opened;
    if (!in->open(path, opened)) {
        throw IoError(path + ": cannot open as an OpenEXR image: " + OiioError(in->geterror()));
    }
    return in;
}

MapGrid GridOf(const OIIO::ImageSpec& spec, const std::string& path) {
    MapGrid grid;
    grid.x_start = ParseDouble(RequiredAttribute(spec, path, "x_start"), path, "x_start");
    grid.dx = ParseDouble(RequiredAttribute(spec, path, "dx"), path, "dx");
    const double n_theta = ParseDouble(RequiredAttribute(spec, path, "n_theta"), path, "n_theta");
    if (n_theta != spec.width) {
        throw IoError(path + ": header attribute pipewall:n_theta must equal the image width " +
                      std::to_string(spec.width) + ", got " + ExactString(n_theta));
    }
    grid.n_theta = spec.width;
    grid.n_x = spec.height;
    if (spec.depth != 1 || spec.nchannels < 1) {
        throw IoError(path + ": expected a flat image with at least one channel, got depth " +
                      std::to_string(spec.depth) + " and " + std::to_string(spec.nchannels) +
                      " channels");
    }
    try {
        ValidateGrid(grid, path);
    } catch (const ConfigError& e) {
        throw IoError(e.what());
    }
    return grid;
}

// The free-form "pipewall:" attributes, without the prefix.
std::map<std::string, std::string> MetadataOf(const OIIO::ImageSpec& spec,
                                              const std::string& path) {
    std::map<std::string, std::string> metadata;
    for (const OIIO::ParamValue& attribute : spec.extra_attribs) {
        const std::string name = attribute.name().string();
        if (name.rfind(kPrefix, 0) != 0) continue;
        const std::string key = name.substr(std::string(kPrefix).size());
        if (!IsGridKey(key)) metadata[key] = attribute.get_string();
    }
    if (metadata.count("units") && metadata["units"] != "mm") {
        throw IoError(path + ": maps must be in millimetres, got units '" + metadata["units"] +
                      "'");
    }
    return metadata;
}

// The size comes from the header, which a damaged or hostile file can make anything: the
// interleaved pixels and the map's layers (five of floats, three of bytes) are allocated only
// within the memory limit.
void CheckReadFitsMemory(const std::string& path, const MapGrid& grid, int nch,
                         double memory_limit_gib) {
    constexpr double kLayerBytesPerPixel = 5 * sizeof(float) + 3;
    const double bytes = double(grid.size()) * (nch * sizeof(float) + kLayerBytesPerPixel);
    const double limit = MemoryLimitBytes(memory_limit_gib);
    if (bytes > limit) {
        throw IoError(path + ": a map of " + std::to_string(grid.n_theta) + " x " +
                      std::to_string(grid.n_x) + " pixels and " + std::to_string(nch) +
                      " channels needs about " + FormatGib(bytes) +
                      " to read, above the memory limit of " + FormatGib(limit) +
                      ", got that size from the file's header");
    }
}

// The pixels as OpenImageIO reads them: the nch channels of a pixel next to each other.
struct InterleavedPixels {
    std::size_t n = 0;
    int nch = 0;
    std::vector<float> values;

    float At(std::size_t p, int c) const { return values[p * nch + c]; }

    std::vector<float> FloatLayer(int c) const {
        std::vector<float> layer(n);
        for (std::size_t p = 0; p < n; ++p) layer[p] = At(p, c);
        return layer;
    }

    std::vector<std::uint8_t> FlagLayer(int c) const {
        std::vector<std::uint8_t> layer(n);
        for (std::size_t p = 0; p < n; ++p) layer[p] = At(p, c) > 0.5f ? 1 : 0;
        return layer;
    }

    std::vector<std::uint8_t> ProvenanceLayer(int c, const std::string& path) const {
        std::vector<std::uint8_t> layer(n);
        for (std::size_t p = 0; p < n; ++p) {
            const float code = At(p, c);
            if (!(code >= 0.0f && code <= float(PixelSource::kOutsideCoverage)) ||
                code != std::floor(code)) {
                throw IoError(path + ": channel 'provenance' holds " + std::to_string(code) +
                              " at pixel " + std::to_string(p) + ", expected a code 0-3");
            }
            layer[p] = static_cast<std::uint8_t>(code);
        }
        return layer;
    }
};

InterleavedPixels ReadPixels(OIIO::ImageInput& in, const MapGrid& grid, const std::string& path,
                             double memory_limit_gib) {
    InterleavedPixels pixels;
    pixels.nch = in.spec().nchannels;
    pixels.n = grid.size();
    CheckReadFitsMemory(path, grid, pixels.nch, memory_limit_gib);
    pixels.values.resize(pixels.n * pixels.nch);
    if (!in.read_image(0, 0, 0, pixels.nch, OIIO::TypeDesc::FLOAT, pixels.values.data())) {
        throw IoError(path + ": cannot read EXR pixels: " + OiioError(in.geterror()));
    }
    in.close();
    return pixels;
}

// Index of the channel called `name`, -1 when the image has none.
int ChannelIndex(const OIIO::ImageSpec& spec, const std::string& name) {
    const auto it = std::find(spec.channelnames.begin(), spec.channelnames.end(), name);
    return it == spec.channelnames.end() ? -1 : static_cast<int>(it - spec.channelnames.begin());
}

}  // namespace

ThicknessMap ReadThicknessExr(const std::string& path, double memory_limit_gib) {
    CheckExrHeaderSizes(path, memory_limit_gib);
    const OIIO::ImageInput::unique_ptr in = OpenExr(path);
    const OIIO::ImageSpec& spec = in->spec();
    ThicknessMap map;
    map.grid = GridOf(spec, path);
    map.metadata = MetadataOf(spec, path);
    const InterleavedPixels pixels = ReadPixels(*in, map.grid, path, memory_limit_gib);

    const int thickness = ChannelIndex(spec, "thickness");
    if (thickness < 0) throw IoError(path + ": not a pipewall map, missing channel 'thickness'");
    map.thickness = pixels.FloatLayer(thickness);
    if (const int c = ChannelIndex(spec, "inner_radius"); c >= 0) {
        map.inner_radius = pixels.FloatLayer(c);
    }
    if (const int c = ChannelIndex(spec, "outer_radius"); c >= 0) {
        map.outer_radius = pixels.FloatLayer(c);
    }
    if (const int c = ChannelIndex(spec, "filled"); c >= 0) map.filled = pixels.FlagLayer(c);
    if (const int c = ChannelIndex(spec, "hole_mask"); c >= 0) map.hole_mask = pixels.FlagLayer(c);
    if (const int c = ChannelIndex(spec, "normal_thickness"); c >= 0) {
        map.normal_thickness = pixels.FloatLayer(c);
    }
    if (const int c = ChannelIndex(spec, "sigma"); c >= 0) map.sigma = pixels.FloatLayer(c);
    if (const int c = ChannelIndex(spec, "provenance"); c >= 0) {
        map.provenance = pixels.ProvenanceLayer(c, path);
    }
    return map;
}

void WriteMapPng(const std::string& path, const MapGrid& grid, const std::vector<float>& values,
                 const std::vector<std::uint8_t>& filled, const MapImageOptions& options) {
    try {
        ValidateGrid(grid, path);
    } catch (const ConfigError& e) {
        throw InputError(e.what());
    }
    if (values.size() != grid.size() || (!filled.empty() && filled.size() != grid.size())) {
        throw InputError(path + ": values and filled must have n_x * n_theta = " +
                         std::to_string(grid.size()) + " entries, got " +
                         std::to_string(values.size()) + " and " + std::to_string(filled.size()));
    }
    const MapPatch patch = MapPatchOf(grid, values);
    MapFigureOptions figure;
    figure.title = options.title;
    figure.label = options.label;
    figure.value_min = options.value_min;
    figure.value_max = options.value_max;
    figure.diverging = options.diverging;
    WriteMapFigure(path, patch, filled, figure);
}

}  // namespace pipewall
