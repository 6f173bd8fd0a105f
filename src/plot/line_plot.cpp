#include "pipewall/plot/line_plot.h"

#include <plplot.h>

#include <algorithm>
#include <cmath>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "plot/detail/colour_range.h"
#include "plot/detail/plot_stream.h"

namespace pipewall {
namespace {

using detail::FormatPlotNumber;
using detail::PlotStream;

constexpr PlotColour kInk{20, 20, 20};
constexpr PlotColour kFrameColour{90, 90, 90};
constexpr PlotColour kGridColour{225, 225, 225};
constexpr PlotColour kWhite{255, 255, 255};
constexpr double kMarkerRadius = 4.5;
constexpr int kLegendSample = 34;
constexpr int kMinWidth = 320;
constexpr int kMinHeight = 240;
// Text metrics of the cairo drivers at the stream's character scale, px: a line of text and the
// mean advance of a character (DejaVu Sans), used to make room for labels and the legend.
constexpr double kTextHeight = 14.0;
constexpr double kCharWidth = 7.5;
// Dashes of 8 px on, 6 px off; PLplot takes them in micrometres at 72 px per inch.
constexpr double kMicronsPerPixel = 25400.0 / 72.0;

bool IsSet(double value) { return !std::isnan(value); }

void DataRange(const std::vector<PlotSeries>& series, bool want_x, AxisScale scale, double& lo,
               double& hi) {
    lo = std::numeric_limits<double>::infinity();
    hi = -std::numeric_limits<double>::infinity();
    for (const PlotSeries& s : series) {
        for (std::size_t k = 0; k < s.x.size(); ++k) {
            if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) continue;
            const double v = want_x ? s.x[k] : s.y[k];
            if (!want_x && scale == AxisScale::kLog10 && !(v > 0.0)) continue;
            lo = std::min(lo, v);
            hi = std::max(hi, v);
        }
    }
}

void ResolveXRange(const std::vector<PlotSeries>& series, const LinePlotOptions& o, PlotFrame& f) {
    double lo = 0.0;
    double hi = 0.0;
    DataRange(series, true, AxisScale::kLinear, lo, hi);
    if (lo == hi) {
        const double half = lo == 0.0 ? 0.5 : 0.1 * std::abs(lo);
        lo -= half;
        hi += half;
    }
    const double pad = 0.03 * (hi - lo);
    f.x_min = IsSet(o.x_min) ? o.x_min : lo - pad;
    f.x_max = IsSet(o.x_max) ? o.x_max : hi + pad;
    if (!(f.x_min < f.x_max)) {
        throw ConfigError("line_plot: x_min must be below x_max, got [" + FormatPlotNumber(f.x_min) +
                          ", " + FormatPlotNumber(f.x_max) + "]");
    }
}

void ResolveYRange(const std::vector<PlotSeries>& series, const LinePlotOptions& o, PlotFrame& f) {
    double lo = 0.0;
    double hi = 0.0;
    DataRange(series, false, o.y_scale, lo, hi);
    if (o.y_scale == AxisScale::kLog10) {
        if (!(lo <= hi)) {  // nothing positive: show one decade above 1
            lo = 1.0;
            hi = 10.0;
        }
        double decade_lo = std::pow(10.0, std::floor(std::log10(lo) + 1e-12));
        double decade_hi = std::pow(10.0, std::ceil(std::log10(hi) - 1e-12));
        if (decade_hi <= decade_lo) decade_hi = decade_lo * 10.0;
        f.y_min = IsSet(o.y_min) ? o.y_min : decade_lo;
        f.y_max = IsSet(o.y_max) ? o.y_max : decade_hi;
    } else {
        if (!(lo <= hi)) {
            lo = 0.0;
            hi = 1.0;
        }
        if (o.y_include_zero) {
            lo = std::min(lo, 0.0);
            hi = std::max(hi, 0.0);
        }
        if (lo == hi) {
            const double half = lo == 0.0 ? 0.5 : 0.1 * std::abs(lo);
            lo -= half;
            hi += half;
        }
        const double pad = 0.05 * (hi - lo);
        // A bound at exactly 0 stays there: counts and errors do not go below it.
        f.y_min = IsSet(o.y_min) ? o.y_min : (lo == 0.0 ? 0.0 : lo - pad);
        f.y_max = IsSet(o.y_max) ? o.y_max : (hi == 0.0 ? 0.0 : hi + pad);
    }
    if (!(f.y_min < f.y_max)) {
        throw ConfigError("line_plot: y_min must be below y_max, got [" + FormatPlotNumber(f.y_min) +
                          ", " + FormatPlotNumber(f.y_max) + "]");
    }
}

// Draws in PlotFrame pixel positions (column c's centre is c) on the page viewport, whose world
// coordinates are pixel edges with y up.
struct Page {
    const PlotStream& stream;
    static double X(double pixel_x) { return pixel_x + 0.5; }
    double Y(double pixel_y) const { return stream.height_px() - (pixel_y + 0.5); }

    void Polyline(const std::vector<double>& px, const std::vector<double>& py) const {
        std::vector<PLFLT> x(px.size());
        std::vector<PLFLT> y(py.size());
        for (std::size_t k = 0; k < py.size(); ++k) {
            x[k] = X(px[k]);
            y[k] = Y(py[k]);
        }
        plline(static_cast<PLINT>(x.size()), x.data(), y.data());
    }

    void Disc(double cx, double cy, bool hollow, PlotColour colour) const {
        // Centred on a pixel, so that the ring of a hollow marker is solid rather than blended.
        cx = std::round(cx);
        cy = std::round(cy);
        constexpr int kSides = 24;
        std::vector<PLFLT> x(kSides + 1);
        std::vector<PLFLT> y(kSides + 1);
        for (int k = 0; k <= kSides; ++k) {
            const double a = 2.0 * M_PI * k / kSides;
            x[k] = X(cx) + kMarkerRadius * std::cos(a);
            y[k] = Y(cy) + kMarkerRadius * std::sin(a);
        }
        stream.SetColour(hollow ? kWhite : colour);
        plfill(kSides, x.data(), y.data());
        stream.SetColour(colour);
        plline(kSides + 1, x.data(), y.data());
    }

    void Text(double px, double py, double justification, const std::string& text) const {
        // plptex centres the text vertically on its reference point.
        plptex(X(px), Y(py), 1.0, 0.0, justification, text.c_str());
    }
};

void SetDashed(bool dashed) {
    if (dashed) {
        PLINT mark = static_cast<PLINT>(8 * kMicronsPerPixel);
        PLINT space = static_cast<PLINT>(6 * kMicronsPerPixel);
        plstyl(1, &mark, &space);
    } else {
        plstyl(0, nullptr, nullptr);
    }
}

// Throws InputError for an unusable series list; checked before any range is worked out.
void CheckSeries(const std::string& path, const std::vector<PlotSeries>& series) {
    if (series.empty()) throw InputError("line_plot: " + path + ": no series to draw");
    bool any_finite = false;
    for (const PlotSeries& s : series) {
        if (s.x.size() != s.y.size()) {
            throw InputError("line_plot: series '" + s.name +
                             "' needs as many x as y values, got " + std::to_string(s.x.size()) +
                             " x and " + std::to_string(s.y.size()) + " y");
        }
        for (std::size_t k = 0; k < s.x.size(); ++k) {
            any_finite = any_finite || (std::isfinite(s.x[k]) && std::isfinite(s.y[k]));
        }
    }
    if (!any_finite) {
        throw InputError("line_plot: " + path + ": no series has a point with finite x and y");
    }
}

// Whether some finite point has no place on the log axis and is pinned to its bottom edge (see
// WriteLinePlot's header comment).
bool AnyPinned(const std::vector<PlotSeries>& series, bool log_y) {
    bool any_pinned = false;
    for (const PlotSeries& s : series) {
        for (std::size_t k = 0; k < s.x.size(); ++k) {
            any_pinned = any_pinned ||
                         (log_y && std::isfinite(s.x[k]) && std::isfinite(s.y[k]) && s.y[k] <= 0);
        }
    }
    return any_pinned;
}

// Layout: title above, tick labels and the titles of the axes left and below, legend right.
void LayOutPlotArea(const std::vector<PlotSeries>& series, const LinePlotOptions& o,
                    bool any_pinned, PlotFrame& f) {
    std::size_t longest_name = 0;
    for (const PlotSeries& s : series) longest_name = std::max(longest_name, s.name.size());
    const int legend_w = kLegendSample + 10 + static_cast<int>(kCharWidth * longest_name);
    f.left = static_cast<int>(16 + 2 * kTextHeight + 7 * kCharWidth);
    f.top = static_cast<int>(16 + (o.title.empty() ? 0 : 2 * kTextHeight));
    f.right = o.width_px - 1 - 16 - legend_w - 20;
    f.bottom = static_cast<int>(o.height_px - 1 - 16 - 3 * kTextHeight -
                                (any_pinned ? 1.5 * kTextHeight : 0));
    if (f.right - f.left < 60 || f.bottom - f.top < 60) {
        throw ConfigError("line_plot: picture too small for its labels and legend, got " +
                          std::to_string(o.width_px) + " x " + std::to_string(o.height_px) + " px");
    }
}

// A series in PlotFrame pixel positions; a point that is not finite is not valid and has no
// position.
struct SeriesPixels {
    std::vector<double> px;
    std::vector<double> py;
    std::vector<char> valid;
    std::vector<char> pinned;
};

SeriesPixels PixelsOf(const PlotSeries& ser, const PlotFrame& frame, bool log_y) {
    SeriesPixels pixels;
    pixels.px.resize(ser.x.size());
    pixels.py.resize(ser.x.size());
    pixels.valid.resize(ser.x.size());
    pixels.pinned.resize(ser.x.size());
    for (std::size_t k = 0; k < ser.x.size(); ++k) {
        pixels.valid[k] = std::isfinite(ser.x[k]) && std::isfinite(ser.y[k]);
        if (!pixels.valid[k]) continue;
        pixels.pinned[k] = log_y && ser.y[k] <= 0.0;
        pixels.px[k] = frame.PixelX(ser.x[k]);
        pixels.py[k] = pixels.pinned[k] ? frame.bottom : frame.PixelY(ser.y[k]);
    }
    return pixels;
}

// The drawing steps of one chart, in the order WriteLinePlot calls them.
struct LineChart {
    const PlotStream& stream;
    const Page page;
    const PlotFrame& frame;
    const LinePlotOptions& options;
    const std::vector<PlotSeries>& series;
    bool log_y;
    bool any_pinned;

    void DrawAxes() const {
        const double x0 = options.reverse_x ? frame.x_max : frame.x_min;
        const double x1 = options.reverse_x ? frame.x_min : frame.x_max;
        const double y0 = log_y ? std::log10(frame.y_min) : frame.y_min;
        const double y1 = log_y ? std::log10(frame.y_max) : frame.y_max;
        // Pixel centres: column c covers [c, c + 1).
        stream.SetPixelViewport(frame.left + 0.5, frame.top + 0.5, frame.right + 0.5,
                                frame.bottom + 0.5, x0, x1, y0, y1);
        const std::string log_option = log_y ? "l" : "";
        plwidth(1.0);
        stream.SetColour(kGridColour);
        plbox("g", 0.0, 0, ("g" + log_option).c_str(), 0.0, 0);
        stream.SetColour(kFrameColour);
        plbox("bcnstf", 0.0, 0, ("bcnstvf" + log_option).c_str(), 0.0, 0);
        stream.SetColour(kInk);
        if (!options.x_label.empty()) plmtex("b", 3.0, 0.5, 0.5, options.x_label.c_str());
        if (!options.y_label.empty()) plmtex("l", 5.2, 0.5, 0.5, options.y_label.c_str());
    }

    void DrawTitleAndNote() const {
        stream.SetPageViewport();
        if (!options.title.empty()) {
            page.Text(options.width_px / 2.0, 16 + 0.5 * kTextHeight, 0.5, options.title);
        }
        if (any_pinned) {
            page.Text(16, options.height_px - 16 - 0.5 * kTextHeight, 0.0,
                      "hollow: zero (or negative) values, drawn on the bottom axis");
        }
    }

    void DrawLines() const {
        // Clip the series to the plot area: the page viewport is the window for the lines, the
        // PLplot clip box is the plot area.
        const double h = options.height_px;
        plvpor((frame.left + 1.0) / options.width_px, frame.right / double(options.width_px),
               1.0 - frame.bottom / h, 1.0 - (frame.top + 1.0) / h);
        plwind(frame.left + 1.0, frame.right, h - frame.bottom, h - (frame.top + 1.0));
        plwidth(2.0);
        for (std::size_t s = 0; s < series.size(); ++s) {
            const PlotSeries& ser = series[s];
            const SeriesPixels pixels = PixelsOf(ser, frame, log_y);
            const std::vector<double>& px = pixels.px;
            const std::vector<double>& py = pixels.py;
            stream.SetColour(SeriesColour(s));
            for (std::size_t k = 1; k < px.size(); ++k) {
                if (!pixels.valid[k - 1] || !pixels.valid[k]) continue;
                SetDashed(ser.style == LineStyle::kDashed || pixels.pinned[k - 1] ||
                          pixels.pinned[k]);
                page.Polyline({px[k - 1], px[k]}, {py[k - 1], py[k]});
            }
            SetDashed(false);
        }
    }

    void DrawMarkers() const {
        // Markers are not clipped: a zero pinned to the bottom edge shows as a whole ring.
        stream.SetPageViewport();
        for (std::size_t s = 0; s < series.size(); ++s) {
            const PlotSeries& ser = series[s];
            if (!ser.markers) continue;
            for (std::size_t k = 0; k < ser.x.size(); ++k) {
                if (!std::isfinite(ser.x[k]) || !std::isfinite(ser.y[k])) continue;
                const bool pinned = log_y && ser.y[k] <= 0.0;
                page.Disc(frame.PixelX(ser.x[k]), pinned ? frame.bottom : frame.PixelY(ser.y[k]),
                          pinned, SeriesColour(s));
            }
        }
    }

    // A line sample (with its dash style and marker) and the name, one row per series.
    void DrawLegend() const {
        const double legend_x = frame.right + 20;
        for (std::size_t s = 0; s < series.size(); ++s) {
            const PlotColour colour = SeriesColour(s);
            const double y = frame.top + 4 + (s + 0.5) * (kTextHeight + 8);
            stream.SetColour(colour);
            SetDashed(series[s].style == LineStyle::kDashed);
            page.Polyline({legend_x, legend_x + kLegendSample - 6}, {y, y});
            SetDashed(false);
            if (series[s].markers) {
                page.Disc(legend_x + (kLegendSample - 6) / 2.0, y, false, colour);
            }
            stream.SetColour(kInk);
            page.Text(legend_x + kLegendSample, y, 0.0, series[s].name);
        }
    }
};

}  // namespace

void LinePlotOptions::Validate() const {
    if (width_px < kMinWidth || height_px < kMinHeight) {
        throw ConfigError("line_plot: picture must be at least 320 x 240 px, got " +
                          std::to_string(width_px) + " x " + std::to_string(height_px));
    }
    if (IsSet(x_min) && IsSet(x_max) && !(x_min < x_max)) {
        throw ConfigError("line_plot: x_min must be below x_max, got [" + FormatPlotNumber(x_min) +
                          ", " + FormatPlotNumber(x_max) + "]");
    }
    if (IsSet(y_min) && IsSet(y_max) && !(y_min < y_max)) {
        throw ConfigError("line_plot: y_min must be below y_max, got [" + FormatPlotNumber(y_min) +
                          ", " + FormatPlotNumber(y_max) + "]");
    }
    if (y_scale == AxisScale::kLog10 && IsSet(y_min) && !(y_min > 0.0)) {
        throw ConfigError("line_plot: y_min must be > 0 on a log axis, got " +
                          FormatPlotNumber(y_min));
    }
    for (const double v : {x_min, x_max, y_min, y_max}) {
        if (IsSet(v) && !std::isfinite(v)) {
            throw ConfigError("line_plot: axis limits must be finite or NaN, got " +
                              FormatPlotNumber(v));
        }
    }
}

double PlotFrame::PixelX(double x) const {
    double t = (x - x_min) / (x_max - x_min);
    if (reverse_x) t = 1.0 - t;
    return left + t * (right - left);
}

double PlotFrame::PixelY(double y) const {
    double t = 0.0;
    if (y_scale == AxisScale::kLog10) {
        if (!(y > 0.0)) return bottom;
        t = (std::log10(y) - std::log10(y_min)) / (std::log10(y_max) - std::log10(y_min));
    } else {
        t = (y - y_min) / (y_max - y_min);
    }
    return bottom - t * (bottom - top);
}

PlotColour SeriesColour(std::size_t k) {
    static constexpr PlotColour kPalette[] = {{31, 119, 180},  {255, 127, 14},  {44, 160, 44},
                                              {214, 39, 40},   {148, 103, 189}, {140, 86, 75},
                                              {227, 119, 194}, {127, 127, 127}};
    return kPalette[k % (sizeof kPalette / sizeof kPalette[0])];
}

PlotFrame WriteLinePlot(const std::string& path, const std::vector<PlotSeries>& series,
                        const LinePlotOptions& options) {
    options.Validate();
    CheckSeries(path, series);
    PlotFrame frame;
    frame.y_scale = options.y_scale;
    frame.reverse_x = options.reverse_x;
    ResolveXRange(series, options, frame);
    ResolveYRange(series, options, frame);
    const bool log_y = options.y_scale == AxisScale::kLog10;
    const bool any_pinned = AnyPinned(series, log_y);
    LayOutPlotArea(series, options, any_pinned, frame);

    WriteFileAtomically(path, [&](const std::string& temporary) {
        PlotStream stream(temporary, options.format, options.width_px, options.height_px);
        const LineChart chart{stream, Page{stream}, frame, options, series, log_y, any_pinned};
        chart.DrawAxes();
        chart.DrawTitleAndNote();
        chart.DrawLines();
        chart.DrawMarkers();
        chart.DrawLegend();
        stream.Finish();
    });
    return frame;
}

}  // namespace pipewall
