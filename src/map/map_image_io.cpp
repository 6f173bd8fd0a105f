#include "pipewall/map/map_image_io.h"

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfPartType.h>
#include <ImfStdIO.h>
#include <ImfStringAttribute.h>
#include <ImfThreading.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <thread>
#include <utility>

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

// 17 digits round-trip every double exactly, which a float attribute would not.
std::string ExactString(double value) { return detail::FormatNumber(value, 17); }

// A layer as OpenEXR writes it: a float layer in place, a byte layer as a float copy.
struct Channel {
    std::string name;
    const float* layer = nullptr;
    std::vector<float> converted;

    const float* Values() const { return layer ? layer : converted.data(); }
};

Channel FloatChannel(const char* name, const std::vector<float>& layer) {
    return {name, layer.data(), {}};
}

Channel ByteChannel(const char* name, const std::vector<std::uint8_t>& layer) {
    return {name, nullptr, std::vector<float>(layer.begin(), layer.end())};
}

std::vector<Channel> ChannelsOf(const ThicknessMap& map) {
    std::vector<Channel> channels;
    channels.push_back(FloatChannel("thickness", map.thickness));
    if (!map.inner_radius.empty())
        channels.push_back(FloatChannel("inner_radius", map.inner_radius));
    if (!map.outer_radius.empty())
        channels.push_back(FloatChannel("outer_radius", map.outer_radius));
    if (!map.filled.empty()) channels.push_back(ByteChannel("filled", map.filled));
    if (!map.hole_mask.empty()) channels.push_back(ByteChannel("hole_mask", map.hole_mask));
    if (!map.normal_thickness.empty()) {
        channels.push_back(FloatChannel("normal_thickness", map.normal_thickness));
    }
    if (!map.sigma.empty()) channels.push_back(FloatChannel("sigma", map.sigma));
    if (!map.provenance.empty()) channels.push_back(ByteChannel("provenance", map.provenance));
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

// The time OpenImageIO stamped its maps with, which pipewall wrote through it until its maps were
// written with OpenEXR directly: EXIF's DateTime in local time, under OpenEXR's name.
std::string CaptureDate() {
    const std::time_t now = std::time(nullptr);
    std::tm local{};
    localtime_r(&now, &local);
    char text[32];
    std::strftime(text, sizeof text, "%Y:%m:%d %H:%M:%S", &local);
    return text;
}

// OpenEXR compresses and decompresses line blocks on its global thread pool, empty unless sized:
// one thread a core, as OpenImageIO sized it.
void UseOpenExrThreads() {
    static const bool sized = [] {
        Imf::setGlobalThreadCount(
            static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
        return true;
    }();
    (void)sized;
}

void WriteExr(const std::string& file, const std::string& path, const ThicknessMap& map) {
    const std::vector<Channel> channels = ChannelsOf(map);
    // The data and display windows are (0, 0) - (n_theta - 1, n_x - 1).
    Imf::Header header(map.grid.n_theta, map.grid.n_x);
    header.setType(Imf::SCANLINEIMAGE);
    // PIZ, lossless like ZIP, for the noisy float layers of a map: on a 2880 x 333 map of 7
    // layers 12.9 MB in 0.26 s, against ZIP's 15.1 MB in 0.34 s (RLE: 21.3 MB in 0.06 s), and
    // read back in 0.35 s against 0.40.
    header.compression() = Imf::PIZ_COMPRESSION;
    header.insert("capDate", Imf::StringAttribute(CaptureDate()));
    for (const auto& [key, value] : map.metadata) {
        header.insert(kPrefix + key, Imf::StringAttribute(value));
    }
    header.insert(std::string(kPrefix) + "units", Imf::StringAttribute("mm"));
    header.insert(std::string(kPrefix) + "x_start",
                  Imf::StringAttribute(ExactString(map.grid.x_start)));
    header.insert(std::string(kPrefix) + "dx", Imf::StringAttribute(ExactString(map.grid.dx)));
    header.insert(std::string(kPrefix) + "n_theta",
                  Imf::StringAttribute(std::to_string(map.grid.n_theta)));
    Imf::FrameBuffer frame_buffer;
    const Imath::Box2i window = header.dataWindow();
    for (const Channel& c : channels) {
        header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
        frame_buffer.insert(c.name, Imf::Slice::Make(Imf::FLOAT, c.Values(), window));
    }

    UseOpenExrThreads();
    // OpenEXR writes the table of line offsets as the file closes, from a destructor that swallows
    // its own errors: the stream's state after it tells whether the file is whole.
    std::ofstream stream(file, std::ios::binary | std::ios::trunc);
    if (!stream) {
        throw IoError(path + ": cannot open for writing: " + std::strerror(errno));
    }
    {
        Imf::StdOFStream exr_stream(stream,
                                    file.c_str());  // outlives the file, which closes into it
        std::unique_ptr<Imf::OutputFile> out;
        try {
            out = std::make_unique<Imf::OutputFile>(exr_stream, header);
        } catch (const std::exception& e) {
            throw IoError(path + ": cannot open for writing: " + e.what());
        }
        try {
            out->setFrameBuffer(frame_buffer);
            out->writePixels(map.grid.n_x);
        } catch (const std::exception& e) {
            throw IoError(path + ": cannot write EXR pixels: " + e.what());
        }
    }
    stream.close();
    if (!stream) throw IoError(path + ": cannot finish EXR file: the write failed");
}

std::string RequiredAttribute(const Imf::Header& header, const std::string& path,
                              const std::string& key) {
    const auto* attribute = header.findTypedAttribute<Imf::StringAttribute>(kPrefix + key);
    if (!attribute || attribute->value().empty()) {
        throw IoError(path + ": not a pipewall map, missing header attribute " + kPrefix + key);
    }
    return attribute->value();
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
double CountChannels(const std::string& channel_list, const std::string& path,
                     const std::string& attribute) {
    // OpenEXR reads the entries up to the lone \0 whatever the stated size, so a list that ends
    // elsewhere would shift every later attribute between this check and OpenEXR (fuzzing found a
    // data window hidden that way, 2.16 GB again; and, behind a second list under another name, a
    // string of 1.85 GB).
    double channels = 0.0;
    std::size_t k = 0;
    while (k < channel_list.size() && channel_list[k] != '\0') {
        k = channel_list.find('\0', k);
        if (k == std::string::npos) break;
        k += 1 + 16;
        ++channels;
    }
    if (k + 1 != channel_list.size()) {
        throw IoError(path + ": EXR header attribute '" + attribute + "' states " +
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
        } else if (type == "chlist") {
            std::string channel_list(static_cast<std::size_t>(size), '\0');
            if (!in.read(channel_list.data(), size)) return;
            const double count = CountChannels(channel_list, path, name);
            if (name == "channels") channels = count;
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

std::unique_ptr<Imf::InputFile> OpenExr(const std::string& path) {
    UseOpenExrThreads();
    try {
        return std::make_unique<Imf::InputFile>(path.c_str());
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot open as an OpenEXR image: " + e.what());
    }
}

int ChannelCount(const Imf::Header& header) {
    int count = 0;
    for (auto it = header.channels().begin(); it != header.channels().end(); ++it) ++count;
    return count;
}

MapGrid GridOf(const Imf::Header& header, const std::string& path) {
    const Imath::Box2i& window = header.dataWindow();
    const long long width = static_cast<long long>(window.max.x) - window.min.x + 1;
    const long long height = static_cast<long long>(window.max.y) - window.min.y + 1;
    MapGrid grid;
    grid.x_start = ParseDouble(RequiredAttribute(header, path, "x_start"), path, "x_start");
    grid.dx = ParseDouble(RequiredAttribute(header, path, "dx"), path, "dx");
    const double n_theta = ParseDouble(RequiredAttribute(header, path, "n_theta"), path, "n_theta");
    if (n_theta != double(width)) {
        throw IoError(path + ": header attribute pipewall:n_theta must equal the image width " +
                      std::to_string(width) + ", got " + ExactString(n_theta));
    }
    const int channels = ChannelCount(header);
    if (channels < 1) {
        throw IoError(path + ": expected a flat image with at least one channel, got depth 1 and " +
                      std::to_string(channels) + " channels");
    }
    if (height > std::numeric_limits<int>::max()) {
        throw IoError(path + ": the EXR header's data window is " + std::to_string(height) +
                      " rows high, more than a map can have");
    }
    grid.n_theta = static_cast<int>(width);  // = n_theta, an int by the check above
    grid.n_x = static_cast<int>(height);
    try {
        ValidateGrid(grid, path);
    } catch (const ConfigError& e) {
        throw IoError(e.what());
    }
    return grid;
}

// The free-form "pipewall:" attributes, without the prefix. pipewall writes them as strings; an
// attribute of another type is not one of them.
std::map<std::string, std::string> MetadataOf(const Imf::Header& header, const std::string& path) {
    std::map<std::string, std::string> metadata;
    for (auto it = header.begin(); it != header.end(); ++it) {
        const std::string name = it.name();
        const auto* text = dynamic_cast<const Imf::StringAttribute*>(&it.attribute());
        if (!text || name.rfind(kPrefix, 0) != 0) continue;
        const std::string key = name.substr(std::string(kPrefix).size());
        if (!IsGridKey(key)) metadata[key] = text->value();
    }
    if (metadata.count("units") && metadata["units"] != "mm") {
        throw IoError(path + ": maps must be in millimetres, got units '" + metadata["units"] +
                      "'");
    }
    return metadata;
}

// The size comes from the header, which a damaged or hostile file can make anything: the
// file's channels and the map's layers (five of floats, three of bytes) are allocated only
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

std::vector<std::uint8_t> FlagLayer(const std::vector<float>& values) {
    std::vector<std::uint8_t> layer(values.size());
    for (std::size_t p = 0; p < values.size(); ++p) layer[p] = values[p] > 0.5f ? 1 : 0;
    return layer;
}

std::vector<std::uint8_t> ProvenanceLayer(const std::vector<float>& values,
                                          const std::string& path) {
    std::vector<std::uint8_t> layer(values.size());
    for (std::size_t p = 0; p < values.size(); ++p) {
        const float code = values[p];
        if (!(code >= 0.0f && code <= float(PixelSource::kOutsideCoverage)) ||
            code != std::floor(code)) {
            throw IoError(path + ": channel 'provenance' holds " + std::to_string(code) +
                          " at pixel " + std::to_string(p) + ", expected a code 0-3");
        }
        layer[p] = static_cast<std::uint8_t>(code);
    }
    return layer;
}

}  // namespace

ThicknessMap ReadThicknessExr(const std::string& path, double memory_limit_gib) {
    CheckExrHeaderSizes(path, memory_limit_gib);
    const std::unique_ptr<Imf::InputFile> in = OpenExr(path);
    const Imf::Header& header = in->header();
    ThicknessMap map;
    map.grid = GridOf(header, path);
    map.metadata = MetadataOf(header, path);
    const Imf::ChannelList& channels = header.channels();
    const int nch = ChannelCount(header);
    CheckReadFitsMemory(path, map.grid, nch, memory_limit_gib);
    if (!channels.findChannel("thickness")) {
        throw IoError(path + ": not a pipewall map, missing channel 'thickness'");
    }

    // Each channel the map has straight into its float layer; OpenEXR converts half or uint
    // channels to float as it reads. The masks and provenance go through a float layer first.
    const std::size_t n = map.grid.size();
    std::vector<float> filled, hole_mask, provenance;
    const std::pair<const char*, std::vector<float>*> layers[] = {
        {"thickness", &map.thickness},
        {"inner_radius", &map.inner_radius},
        {"outer_radius", &map.outer_radius},
        {"normal_thickness", &map.normal_thickness},
        {"sigma", &map.sigma},
        {"filled", &filled},
        {"hole_mask", &hole_mask},
        {"provenance", &provenance}};
    Imf::FrameBuffer frame_buffer;
    const Imath::Box2i& window = header.dataWindow();
    for (const auto& [name, layer] : layers) {
        if (!channels.findChannel(name)) continue;
        layer->resize(n);
        frame_buffer.insert(name, Imf::Slice::Make(Imf::FLOAT, layer->data(), window));
    }
    try {
        in->setFrameBuffer(frame_buffer);
        in->readPixels(window.min.y, window.max.y);
    } catch (const std::exception& e) {
        throw IoError(path + ": cannot read EXR pixels: " + e.what());
    }
    if (!filled.empty()) map.filled = FlagLayer(filled);
    if (!hole_mask.empty()) map.hole_mask = FlagLayer(hole_mask);
    if (!provenance.empty()) map.provenance = ProvenanceLayer(provenance, path);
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
