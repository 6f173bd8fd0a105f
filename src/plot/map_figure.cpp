#include "pipewall/plot/map_figure.h"

#include <plplot.h>

#include <algorithm>
#include <cmath>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "plot/detail/colour_range.h"
#include "plot/detail/map_drawing.h"
#include "plot/detail/plot_stream.h"

namespace pipewall {
namespace {

using detail::PlotStream;

constexpr PlotColour kInk{20, 20, 20};
constexpr PlotColour kWhite{255, 255, 255};
constexpr double kRadToDeg = 180.0 / M_PI;
// A map many times longer than wide (a short section of a wide pipe) would be a sliver.
constexpr int kMaxAspect = 3;
constexpr int kMargin = 16;
constexpr int kBarWidth = 24;
// A line of text at the stream's character scale, px (see plot_stream.cpp).
constexpr double kTextHeight = 14.0;

// The picture of the patch after block-averaging: rows along x, columns along θ.
struct Display {
    int rows = 0;
    int cols = 0;
    std::vector<double> values;        // NaN = no data
    std::vector<std::uint8_t> filled;  // most of the block's finite values filled
};

Display Downsample(const MapPatch& patch, const std::vector<std::uint8_t>& filled, int factor) {
    Display d;
    d.rows = (patch.rows + factor - 1) / factor;
    d.cols = (patch.cols + factor - 1) / factor;
    d.values.assign(static_cast<std::size_t>(d.rows) * d.cols, 0.0);
    d.filled.assign(d.values.size(), 0);
    std::vector<int> finite(d.values.size(), 0);
    std::vector<int> finite_filled(d.values.size(), 0);
    for (int i = 0; i < patch.rows; ++i) {
        for (int j = 0; j < patch.cols; ++j) {
            const std::size_t p = static_cast<std::size_t>(i) * patch.cols + j;
            const float v = patch.values[p];
            if (!std::isfinite(v)) continue;
            const std::size_t q = static_cast<std::size_t>(i / factor) * d.cols + j / factor;
            d.values[q] += v;
            ++finite[q];
            if (!filled.empty() && filled[p]) ++finite_filled[q];
        }
    }
    for (std::size_t q = 0; q < d.values.size(); ++q) {
        d.values[q] =
            finite[q] > 0 ? d.values[q] / finite[q] : std::numeric_limits<double>::quiet_NaN();
        d.filled[q] = finite[q] > 0 && 2 * finite_filled[q] >= finite[q];
    }
    return d;
}

}  // namespace

void MapFigureOptions::Validate() const {
    if (map_long_side_px < 100 || map_long_side_px > 4000) {
        throw ConfigError("map_figure: map_long_side_px must be in [100, 4000], got " +
                          std::to_string(map_long_side_px));
    }
    if (!std::isnan(value_min) && !std::isnan(value_max) && !(value_min <= value_max)) {
        throw ConfigError("map_figure: value_min must not exceed value_max, got [" +
                          detail::FormatPlotNumber(value_min) + ", " +
                          detail::FormatPlotNumber(value_max) + "]");
    }
}

MapFigureFrame WriteMapFigure(const std::string& path, const MapPatch& patch,
                              const std::vector<std::uint8_t>& filled,
                              const MapFigureOptions& options) {
    options.Validate();
    if (patch.empty() || patch.values.size() != static_cast<std::size_t>(patch.rows) * patch.cols ||
        (!filled.empty() && filled.size() != patch.values.size())) {
        throw InputError("map_figure: " + path + ": a " + std::to_string(patch.rows) + " x " +
                         std::to_string(patch.cols) + " map needs as many values and filled "
                         "flags (or none), got " + std::to_string(patch.values.size()) + " and " +
                         std::to_string(filled.size()));
    }
    if (!(patch.dx > 0.0) || !(patch.dtheta > 0.0)) {
        throw InputError("map_figure: " + path + ": steps must be > 0, got dx " +
                         detail::FormatPlotNumber(patch.dx) + " mm, dtheta " +
                         detail::FormatPlotNumber(patch.dtheta) + " rad");
    }
    detail::ValueRange data;
    data.Extend(patch.values);
    const detail::ValueRange range = detail::ResolveColourRange(
        data, options.diverging, options.value_min, options.value_max, "map_figure");

    const int long_cells = std::max(patch.rows, patch.cols);
    const int factor = (long_cells + options.map_long_side_px - 1) / options.map_long_side_px;
    const Display d = Downsample(patch, filled, factor);
    const double scale = static_cast<double>(options.map_long_side_px) / long_cells;
    const int min_side = options.map_long_side_px / kMaxAspect;
    const int map_w = std::max(min_side, static_cast<int>(std::lround(patch.rows * scale)));
    const int map_h = std::max(min_side, static_cast<int>(std::lround(patch.cols * scale)));
    const bool any_filled =
        std::any_of(d.filled.begin(), d.filled.end(), [](std::uint8_t f) { return f != 0; });

    MapFigureFrame frame;
    frame.value_min = range.lo;
    frame.value_max = range.hi;
    frame.left = kMargin + 3 * kTextHeight + 45;
    frame.top = kMargin + (options.title.empty() ? 0.5 : 2.5) * kTextHeight;
    frame.right = frame.left + map_w;
    frame.bottom = frame.top + map_h;
    frame.bar_left = frame.right + 30;
    frame.bar_right = frame.bar_left + kBarWidth;
    frame.bar_top = frame.top + kTextHeight;
    // Room under the bar for the no-data and filled swatches.
    frame.bar_bottom = std::max(frame.bar_top + 100, frame.bottom - 3 * kTextHeight);
    frame.width_px = static_cast<int>(frame.bar_right + 100 + 3 * kTextHeight + kMargin);
    frame.height_px =
        static_cast<int>(std::max(frame.bottom + 3.5 * kTextHeight, frame.bar_bottom + 4.5 * kTextHeight) +
                         kMargin);

    const double x0 = patch.x_start - 0.5 * patch.dx;
    const double x1 = patch.x_start + (patch.rows - 0.5) * patch.dx;
    const double t0 = (patch.theta_start - 0.5 * patch.dtheta) * kRadToDeg;
    const double t1 = (patch.theta_start + (patch.cols - 0.5) * patch.dtheta) * kRadToDeg;

    WriteFileAtomically(path, [&](const std::string& temporary) {
        PlotStream stream(temporary, options.format, frame.width_px, frame.height_px);
        detail::SetColourMap(options.diverging);
        stream.SetPixelViewport(frame.left, frame.top, frame.right, frame.bottom, x0, x1, t0, t1);
        detail::DrawLayer(stream, d.rows, d.cols, d.values, x0, x1, t0, t1, range.lo, range.hi,
                          options.diverging);
        if (any_filled) {
            stream.SetColour(kWhite);
            detail::HatchFlagged(d.rows, d.cols, d.filled, x0, x1, t0, t1,
                                 static_cast<double>(map_w) / d.rows);
        }
        stream.SetColour(kInk);
        plwidth(1.0);
        // Quarter turns are the natural θ ticks when the map spans most of the turn.
        plbox("bcnst", 0.0, 0, "bcnstv", t1 - t0 > 180.0 ? 90.0 : 0.0, 0);
        plmtex("b", 3.0, 0.5, 0.5, "x [mm]");
        plmtex("l", 4.4, 0.5, 0.5, "θ [°]");
        if (!options.title.empty()) plmtex("t", 1.5, 0.0, 0.0, options.title.c_str());

        detail::DrawColourBar(stream, frame.bar_left, frame.bar_top, frame.bar_right,
                              frame.bar_bottom, range.lo, range.hi, options.label);
        detail::DrawSwatches(stream, frame.bar_left, frame.bar_bottom + 2.0 * kTextHeight,
                             any_filled, options.diverging);
        stream.Finish();
    });
    return frame;
}

}  // namespace pipewall
