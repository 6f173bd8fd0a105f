#include "pipewall/map/map_image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <type_traits>

#include "map/detail/axis_ticks.h"
#include "map/detail/colormap.h"
#include "map/detail/format.h"
#include "map/detail/png_writer.h"
#include "map/detail/raster.h"
#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/memory_limit.h"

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
    spec.attribute("compression", "zip");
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
    if (!out) throw IoError(path + ": cannot create an EXR writer: " + detail::OiioError(""));
    if (!out->open(file, spec))
        throw IoError(path + ": cannot open for writing: " + detail::OiioError(out->geterror()));
    if (!out->write_image(OIIO::TypeDesc::FLOAT, interleaved.data())) {
        const std::string error = detail::OiioError(out->geterror());
        out->close();
        throw IoError(path + ": cannot write EXR pixels: " + error);
    }
    if (!out->close())
        throw IoError(path + ": cannot finish EXR file: " + detail::OiioError(out->geterror()));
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

// --- PNG rendering -----------------------------------------------------------------------------

constexpr int kMaxMapSide = 2000;
constexpr int kMinMapSide = 400;

// The picture of the map after block-averaging (large maps) or before pixel replication (small).
struct Display {
    int rows = 0;
    int cols = 0;
    std::vector<double> values;        // NaN = no data
    std::vector<std::uint8_t> filled;  // majority of the block's finite values filled
};

Display Downsample(const MapGrid& grid, const std::vector<float>& values,
                   const std::vector<std::uint8_t>& filled, int factor_x, int factor_theta) {
    Display d;
    d.rows = (grid.n_x + factor_x - 1) / factor_x;
    d.cols = (grid.n_theta + factor_theta - 1) / factor_theta;
    d.values.assign(static_cast<std::size_t>(d.rows) * d.cols, 0.0);
    d.filled.assign(d.values.size(), 0);
    std::vector<int> finite(d.values.size(), 0);
    std::vector<int> finite_filled(d.values.size(), 0);
    for (int i = 0; i < grid.n_x; ++i) {
        for (int j = 0; j < grid.n_theta; ++j) {
            const float v = values[grid.Index(i, j)];
            if (!std::isfinite(v)) continue;
            const std::size_t q =
                static_cast<std::size_t>(i / factor_x) * d.cols + j / factor_theta;
            d.values[q] += v;
            ++finite[q];
            if (!filled.empty() && filled[grid.Index(i, j)]) ++finite_filled[q];
        }
    }
    for (std::size_t q = 0; q < d.values.size(); ++q) {
        d.values[q] =
            finite[q] > 0 ? d.values[q] / finite[q] : std::numeric_limits<double>::quiet_NaN();
        d.filled[q] = finite[q] > 0 && 2 * finite_filled[q] >= finite[q];
    }
    return d;
}

std::string FormatTick(double value, double step) {
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(step) - 1e-9)));
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
    return buffer;
}

detail::Rgb Lighten(detail::Rgb c) {
    for (auto& v : c) v = static_cast<std::uint8_t>((v + 255) / 2);
    return c;
}

detail::Canvas RenderMap(const MapGrid& grid, const std::vector<float>& values,
                         const std::vector<std::uint8_t>& filled, const MapImageOptions& options) {
    detail::ValueRange data;
    data.Extend(values);
    const detail::ValueRange range = detail::ResolveColourRange(
        data, options.diverging, options.value_min, options.value_max, "map_png");
    const double lo = range.lo;
    const double hi = range.hi;
    const auto colour_of = [&](double v) {
        const double t = (v - lo) / (hi - lo);
        return options.diverging ? detail::Diverging(t) : detail::Viridis(t);
    };

    // θ runs across (columns), x down (rows), as in the EXR. One factor for both axes keeps map
    // pixels square: block-average when the long side exceeds kMaxMapSide, replicate pixels
    // when it is below kMinMapSide.
    const int long_side = std::max(grid.n_x, grid.n_theta);
    const int shrink = (long_side + kMaxMapSide - 1) / kMaxMapSide;
    const int grow = std::max(1, kMinMapSide / long_side);
    const Display d = Downsample(grid, values, filled, shrink, shrink);
    const int map_w = d.cols * grow;
    const int map_h = d.rows * grow;

    const int text_h = detail::TextHeight(detail::kTextScale);
    const int title_h = text_h + 10;
    const int bar_w = 24;
    const int bar_h = std::max(200, map_h - title_h - 3 * (text_h + 8));
    double step = 0.0;
    const std::vector<double> ticks = detail::LinearTicks(lo, hi, 5, step);
    std::vector<std::string> tick_labels;
    int label_w = 0;
    for (const double t : ticks) {
        tick_labels.push_back(FormatTick(t, step));
        label_w = std::max(label_w, detail::TextWidth(tick_labels.back(), detail::kTextScale));
    }
    const bool any_filled =
        std::any_of(d.filled.begin(), d.filled.end(), [](std::uint8_t f) { return f != 0; });
    const std::string no_data = "no data";
    const std::string filled_text = "filled";
    const int legend_w = text_h + 6 + detail::TextWidth(no_data, detail::kTextScale);
    const int panel_w = std::max({bar_w + detail::kTickGap + label_w,
                                  detail::TextWidth(options.label, detail::kTextScale), legend_w});
    char caption_x[96];
    char caption_theta[96];
    std::snprintf(caption_x, sizeof caption_x, "x %.6g - %.6g mm (down)", grid.X(0),
                  grid.X(grid.n_x - 1));
    std::snprintf(caption_theta, sizeof caption_theta, "theta 0 - %.6g deg (across)",
                  360.0 - 360.0 / grid.n_theta);
    const int caption_y = detail::kMargin + map_h + 10;
    const int caption_w = std::max(detail::TextWidth(caption_x, detail::kTextScale),
                                   detail::TextWidth(caption_theta, detail::kTextScale));
    const int panel_x = detail::kMargin + std::max(map_w, caption_w) + 24;
    const int bar_x = panel_x;
    const int bar_y = detail::kMargin + title_h + text_h / 2;
    const int legend_y = bar_y + bar_h + text_h;
    const int width = panel_x + panel_w + detail::kMargin;
    const int height =
        std::max(caption_y + 2 * text_h + 6, legend_y + 2 * (text_h + 8)) + detail::kMargin;

    detail::Canvas canvas(width, height, detail::kWhite);
    for (int r = 0; r < d.rows; ++r) {
        for (int c = 0; c < d.cols; ++c) {
            const std::size_t q = static_cast<std::size_t>(r) * d.cols + c;
            const detail::Rgb base =
                std::isfinite(d.values[q]) ? colour_of(d.values[q]) : detail::kNoDataGrey;
            for (int y = r * grow; y < (r + 1) * grow; ++y) {
                for (int x = c * grow; x < (c + 1) * grow; ++x) {
                    // Diagonal hatching: filled pixels keep their colour on 2 of every 4 diagonals.
                    const bool hatch = d.filled[q] && ((x + y) % 4) < 2;
                    canvas.Set(detail::kMargin + x, detail::kMargin + y,
                               hatch ? Lighten(base) : base);
                }
            }
        }
    }

    detail::DrawText(canvas, detail::kMargin, caption_y, caption_x, detail::kTextScale,
                     detail::kInk);
    detail::DrawText(canvas, detail::kMargin, caption_y + text_h + 6, caption_theta,
                     detail::kTextScale, detail::kInk);
    detail::DrawText(canvas, panel_x, detail::kMargin, options.label, detail::kTextScale,
                     detail::kInk);
    for (int y = 0; y < bar_h; ++y) {
        const double v = hi - (hi - lo) * y / (bar_h - 1);
        canvas.FillRect(bar_x, bar_y + y, bar_x + bar_w, bar_y + y + 1, colour_of(v));
    }
    for (std::size_t k = 0; k < ticks.size(); ++k) {
        const int y =
            bar_y + static_cast<int>(std::lround((hi - ticks[k]) / (hi - lo) * (bar_h - 1)));
        canvas.FillRect(bar_x + bar_w, y, bar_x + bar_w + 4, y + 1, detail::kInk);
        detail::DrawText(canvas, bar_x + bar_w + detail::kTickGap, y - text_h / 2, tick_labels[k],
                         detail::kTextScale, detail::kInk);
    }
    canvas.FillRect(bar_x, legend_y, bar_x + text_h, legend_y + text_h, detail::kNoDataGrey);
    detail::DrawText(canvas, bar_x + text_h + 6, legend_y, no_data, detail::kTextScale,
                     detail::kInk);
    if (any_filled) {
        const int y0 = legend_y + text_h + 8;
        const detail::Rgb sample =
            options.diverging ? detail::Diverging(0.1) : detail::Viridis(0.5);
        for (int y = 0; y < text_h; ++y) {
            for (int x = 0; x < text_h; ++x) {
                canvas.Set(bar_x + x, y0 + y, ((x + y) % 4) < 2 ? Lighten(sample) : sample);
            }
        }
        detail::DrawText(canvas, bar_x + text_h + 6, y0, filled_text, detail::kTextScale,
                         detail::kInk);
    }
    return canvas;
}

}  // namespace

void WriteThicknessExr(const std::string& path, const ThicknessMap& map) {
    CheckWritable(path, map);
    WriteFileAtomically(path,
                        [&](const std::string& temporary) { WriteExr(temporary, path, map); });
}

namespace {

// Debian's OpenEXR 3.1 allocates a string attribute at the size its header states before reading
// it: fuzzing found a 1 KB damaged map claiming 1.8 GB. Every attribute of the (first) header
// must fit in the file; a file too short for a header is left to the reader to refuse.
void CheckExrAttributeSizes(const std::string& path) {
    std::error_code error;
    const std::uint64_t file_size = std::filesystem::file_size(path, error);
    std::ifstream in(path, std::ios::binary);
    char magic_and_version[8];
    if (error || !in.read(magic_and_version, sizeof magic_and_version)) return;
    for (;;) {
        std::string name, type;
        if (!std::getline(in, name, '\0') || name.empty() || !std::getline(in, type, '\0')) return;
        std::int32_t size = 0;  // little-endian, as EXR is and as the hosts pipewall builds on
        if (!in.read(reinterpret_cast<char*>(&size), sizeof size)) return;
        const std::uint64_t at = static_cast<std::uint64_t>(in.tellg());
        if (size < 0 || static_cast<std::uint64_t>(size) > file_size - at) {
            throw IoError(path + ": EXR header attribute '" + name + "' claims " +
                          std::to_string(size) + " bytes, got a file of " +
                          std::to_string(file_size) + " bytes");
        }
        in.seekg(size, std::ios::cur);
    }
}

}  // namespace

ThicknessMap ReadThicknessExr(const std::string& path, double memory_limit_gib) {
    CheckExrAttributeSizes(path);
    // The OpenEXR reader only: ImageInput::open would hand a file the EXR reader refuses to every
    // other format's reader in turn.
    auto in = OIIO::ImageInput::create("openexr");
    if (!in) throw IoError(path + ": no OpenEXR reader: " + detail::OiioError(""));
    OIIO::ImageSpec opened;
    if (!in->open(path, opened)) {
        throw IoError(path + ": cannot open as an OpenEXR image: " +
                      detail::OiioError(in->geterror()));
    }
    const OIIO::ImageSpec& spec = in->spec();
    ThicknessMap map;
    map.grid.x_start = ParseDouble(RequiredAttribute(spec, path, "x_start"), path, "x_start");
    map.grid.dx = ParseDouble(RequiredAttribute(spec, path, "dx"), path, "dx");
    const double n_theta = ParseDouble(RequiredAttribute(spec, path, "n_theta"), path, "n_theta");
    if (n_theta != spec.width) {
        throw IoError(path + ": header attribute pipewall:n_theta must equal the image width " +
                      std::to_string(spec.width) + ", got " + ExactString(n_theta));
    }
    map.grid.n_theta = spec.width;
    map.grid.n_x = spec.height;
    if (spec.depth != 1 || spec.nchannels < 1) {
        throw IoError(path + ": expected a flat image with at least one channel, got depth " +
                      std::to_string(spec.depth) + " and " + std::to_string(spec.nchannels) +
                      " channels");
    }
    try {
        ValidateGrid(map.grid, path);
    } catch (const ConfigError& e) {
        throw IoError(e.what());
    }
    for (const OIIO::ParamValue& attribute : spec.extra_attribs) {
        const std::string name = attribute.name().string();
        if (name.rfind(kPrefix, 0) != 0) continue;
        const std::string key = name.substr(std::string(kPrefix).size());
        if (!IsGridKey(key)) map.metadata[key] = attribute.get_string();
    }
    if (map.metadata.count("units") && map.metadata["units"] != "mm") {
        throw IoError(path + ": maps must be in millimetres, got units '" + map.metadata["units"] +
                      "'");
    }

    const int nch = spec.nchannels;
    const std::size_t n = map.grid.size();
    // The size comes from the header, which a damaged or hostile file can make anything: the
    // interleaved pixels and the map's layers (five of floats, three of bytes) are allocated only
    // within the memory limit.
    constexpr double kLayerBytesPerPixel = 5 * sizeof(float) + 3;
    const double bytes = double(n) * (nch * sizeof(float) + kLayerBytesPerPixel);
    const double limit = MemoryLimitBytes(memory_limit_gib);
    if (bytes > limit) {
        throw IoError(path + ": a map of " + std::to_string(map.grid.n_theta) + " x " +
                      std::to_string(map.grid.n_x) + " pixels and " + std::to_string(nch) +
                      " channels needs about " + FormatGib(bytes) +
                      " to read, above the memory limit of " + FormatGib(limit) +
                      ", got that size from the file's header");
    }
    std::vector<float> interleaved(n * nch);
    if (!in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, interleaved.data())) {
        throw IoError(path + ": cannot read EXR pixels: " + detail::OiioError(in->geterror()));
    }
    in->close();
    const auto channel = [&](const std::string& name) {
        const auto it = std::find(spec.channelnames.begin(), spec.channelnames.end(), name);
        return it == spec.channelnames.end() ? -1
                                             : static_cast<int>(it - spec.channelnames.begin());
    };
    const auto extract = [&](int c, auto& layer) {
        layer.resize(n);
        for (std::size_t p = 0; p < n; ++p) {
            const float v = interleaved[p * nch + c];
            using T = typename std::decay_t<decltype(layer)>::value_type;
            if constexpr (std::is_same_v<T, float>) {
                layer[p] = v;
            } else {
                layer[p] = v > 0.5f ? 1 : 0;
            }
        }
    };
    const int thickness = channel("thickness");
    if (thickness < 0) throw IoError(path + ": not a pipewall map, missing channel 'thickness'");
    extract(thickness, map.thickness);
    if (const int c = channel("inner_radius"); c >= 0) extract(c, map.inner_radius);
    if (const int c = channel("outer_radius"); c >= 0) extract(c, map.outer_radius);
    if (const int c = channel("filled"); c >= 0) extract(c, map.filled);
    if (const int c = channel("hole_mask"); c >= 0) extract(c, map.hole_mask);
    if (const int c = channel("normal_thickness"); c >= 0) extract(c, map.normal_thickness);
    if (const int c = channel("sigma"); c >= 0) extract(c, map.sigma);
    if (const int c = channel("provenance"); c >= 0) {
        map.provenance.resize(n);
        for (std::size_t p = 0; p < n; ++p) {
            const float code = interleaved[p * nch + c];
            if (!(code >= 0.0f && code <= float(PixelSource::kOutsideCoverage)) ||
                code != std::floor(code)) {
                throw IoError(path + ": channel 'provenance' holds " + std::to_string(code) +
                              " at pixel " + std::to_string(p) + ", expected a code 0-3");
            }
            map.provenance[p] = static_cast<std::uint8_t>(code);
        }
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
    const detail::Canvas canvas = RenderMap(grid, values, filled, options);
    detail::WriteCanvasPng(path, canvas);
}

}  // namespace pipewall
