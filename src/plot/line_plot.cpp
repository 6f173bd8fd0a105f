#include "pipewall/plot/line_plot.h"

#include <algorithm>
#include <cmath>

#include "map/detail/axis_ticks.h"
#include "map/detail/format.h"
#include "map/detail/png_writer.h"
#include "map/detail/raster.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using detail::Canvas;
using detail::Rgb;

constexpr Rgb kFrame{90, 90, 90};
constexpr Rgb kGrid{225, 225, 225};
constexpr int kTickLength = 5;
constexpr int kMarkerRadius = 4;
constexpr int kLegendSample = 34;
// Dash centres run 6 px of every 14; the 2 px dots widen each dash to 8 px on, 6 px off.
constexpr double kDashOn = 6.0;
constexpr double kDashPeriod = 14.0;
constexpr int kMinWidth = 320;
constexpr int kMinHeight = 240;

bool IsSet(double value) { return !std::isnan(value); }

// A point as drawn: `pinned` marks a value <= 0 held at the bottom of a log axis.
struct DrawPoint {
    bool valid = false;
    bool pinned = false;
    double px = 0.0;
    double py = 0.0;
};

struct Ticks {
    std::vector<double> major;  // data values
    std::vector<std::string> labels;
    std::vector<double> minor;  // log axis only
};

Ticks LinearAxisTicks(double lo, double hi) {
    Ticks ticks;
    double step = 1.0;
    ticks.major = detail::LinearTicks(lo, hi, 5, step);
    for (const double t : ticks.major) ticks.labels.push_back(detail::FormatLinearTick(t, step));
    return ticks;
}

Ticks LogAxisTicks(double lo, double hi) {
    Ticks ticks;
    const int first = static_cast<int>(std::ceil(std::log10(lo) - 1e-9));
    const int last = static_cast<int>(std::floor(std::log10(hi) + 1e-9));
    // At most about eight labelled decades; the others keep their grid line's minor ticks only.
    const int every = std::max(1, (last - first + 8) / 8);
    for (int e = first; e <= last; ++e) {
        if ((e - first) % every != 0) continue;
        ticks.major.push_back(std::pow(10.0, e));
        ticks.labels.push_back(detail::FormatDecade(e));
    }
    for (int e = first - 1; e <= last; ++e) {
        for (int m = 2; m <= 9; ++m) {
            const double v = m * std::pow(10.0, e);
            if (v >= lo && v <= hi) ticks.minor.push_back(v);
        }
    }
    return ticks;
}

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
        throw ConfigError("line_plot: x_min must be below x_max, got [" +
                          detail::FormatNumber(f.x_min) + ", " + detail::FormatNumber(f.x_max) +
                          "]");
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
        throw ConfigError("line_plot: y_min must be below y_max, got [" +
                          detail::FormatNumber(f.y_min) + ", " + detail::FormatNumber(f.y_max) +
                          "]");
    }
}

// Fills a w × w square whose top-left corner is at the rounded position, inside the clip box.
void Dot(Canvas& canvas, double x, double y, int w, const PlotFrame& clip, Rgb colour) {
    const int x0 = static_cast<int>(std::lround(x - 0.5 * (w - 1)));
    const int y0 = static_cast<int>(std::lround(y - 0.5 * (w - 1)));
    canvas.FillRect(std::max(x0, clip.left), std::max(y0, clip.top),
                    std::min(x0 + w, clip.right + 1), std::min(y0 + w, clip.bottom + 1), colour);
}

void Line(Canvas& canvas, const DrawPoint& a, const DrawPoint& b, bool dashed,
          const PlotFrame& clip, Rgb colour) {
    const double dx = b.px - a.px;
    const double dy = b.py - a.py;
    const double length = std::hypot(dx, dy);
    const int steps = std::max(1, static_cast<int>(std::ceil(length * 2.0)));
    for (int s = 0; s <= steps; ++s) {
        const double t = static_cast<double>(s) / steps;
        if (dashed && std::fmod(t * length, kDashPeriod) >= kDashOn) continue;
        Dot(canvas, a.px + t * dx, a.py + t * dy, 2, clip, colour);
    }
}

void Disc(Canvas& canvas, double cx, double cy, bool hollow, Rgb colour) {
    const int x0 = static_cast<int>(std::lround(cx));
    const int y0 = static_cast<int>(std::lround(cy));
    const double outer = kMarkerRadius + 0.5;
    const double inner = kMarkerRadius - 1.5;
    for (int y = -kMarkerRadius; y <= kMarkerRadius; ++y) {
        for (int x = -kMarkerRadius; x <= kMarkerRadius; ++x) {
            const double r = std::hypot(x, y);
            if (r > outer) continue;
            canvas.Set(x0 + x, y0 + y, hollow && r < inner ? detail::kWhite : colour);
        }
    }
}

}  // namespace

void LinePlotOptions::Validate() const {
    if (width_px < kMinWidth || height_px < kMinHeight) {
        throw ConfigError("line_plot: picture must be at least 320 x 240 px, got " +
                          std::to_string(width_px) + " x " + std::to_string(height_px));
    }
    if (IsSet(x_min) && IsSet(x_max) && !(x_min < x_max)) {
        throw ConfigError("line_plot: x_min must be below x_max, got [" +
                          detail::FormatNumber(x_min) + ", " + detail::FormatNumber(x_max) + "]");
    }
    if (IsSet(y_min) && IsSet(y_max) && !(y_min < y_max)) {
        throw ConfigError("line_plot: y_min must be below y_max, got [" +
                          detail::FormatNumber(y_min) + ", " + detail::FormatNumber(y_max) + "]");
    }
    if (y_scale == AxisScale::kLog10 && IsSet(y_min) && !(y_min > 0.0)) {
        throw ConfigError("line_plot: y_min must be > 0 on a log axis, got " +
                          detail::FormatNumber(y_min));
    }
    for (const double v : {x_min, x_max, y_min, y_max}) {
        if (IsSet(v) && !std::isfinite(v)) {
            throw ConfigError("line_plot: axis limits must be finite or NaN, got " +
                              detail::FormatNumber(v));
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

PlotFrame WriteLinePlotPng(const std::string& path, const std::vector<PlotSeries>& series,
                           const LinePlotOptions& options) {
    options.Validate();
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

    PlotFrame frame;
    frame.y_scale = options.y_scale;
    frame.reverse_x = options.reverse_x;
    ResolveXRange(series, options, frame);
    ResolveYRange(series, options, frame);
    const bool log_y = options.y_scale == AxisScale::kLog10;
    const Ticks x_ticks = LinearAxisTicks(frame.x_min, frame.x_max);
    const Ticks y_ticks =
        log_y ? LogAxisTicks(frame.y_min, frame.y_max) : LinearAxisTicks(frame.y_min, frame.y_max);

    bool any_pinned = false;
    for (const PlotSeries& s : series) {
        for (std::size_t k = 0; k < s.x.size(); ++k) {
            any_pinned = any_pinned ||
                         (log_y && std::isfinite(s.x[k]) && std::isfinite(s.y[k]) && s.y[k] <= 0);
        }
    }

    // Layout: title and y title above, tick labels and x title below, legend on the right.
    const int text_h = detail::TextHeight(detail::kTextScale);
    int y_label_w = 0;
    for (const std::string& l : y_ticks.labels) {
        y_label_w = std::max(y_label_w, detail::TextWidth(l, detail::kTextScale));
    }
    int legend_w = 0;
    for (const PlotSeries& s : series) {
        legend_w = std::max(legend_w, detail::TextWidth(s.name, detail::kTextScale));
    }
    legend_w += kLegendSample + 10;
    const std::string note = "hollow: zero (or negative) values, drawn on the bottom axis";
    frame.left = detail::kMargin + y_label_w + kTickLength + 6;
    frame.top = detail::kMargin + (options.title.empty() ? 0 : text_h + 12) +
                (options.y_label.empty() ? 0 : text_h + 8) + text_h / 2;
    frame.right = options.width_px - 1 - detail::kMargin - legend_w - 20;
    frame.bottom = options.height_px - 1 - detail::kMargin - (text_h + kTickLength + 6) -
                   (options.x_label.empty() ? 0 : text_h + 10) - (any_pinned ? text_h + 8 : 0);
    if (frame.right - frame.left < 60 || frame.bottom - frame.top < 60) {
        throw ConfigError("line_plot: picture too small for its labels and legend, got " +
                          std::to_string(options.width_px) + " x " +
                          std::to_string(options.height_px) + " px");
    }

    Canvas canvas(options.width_px, options.height_px, detail::kWhite);
    // Grid lines, then the frame over them.
    for (const double t : x_ticks.major) {
        const int x = static_cast<int>(std::lround(frame.PixelX(t)));
        canvas.FillRect(x, frame.top, x + 1, frame.bottom + 1, kGrid);
    }
    for (const double t : y_ticks.major) {
        const int y = static_cast<int>(std::lround(frame.PixelY(t)));
        canvas.FillRect(frame.left, y, frame.right + 1, y + 1, kGrid);
    }
    canvas.FillRect(frame.left, frame.top, frame.right + 1, frame.top + 1, kFrame);
    canvas.FillRect(frame.left, frame.bottom, frame.right + 1, frame.bottom + 1, kFrame);
    canvas.FillRect(frame.left, frame.top, frame.left + 1, frame.bottom + 1, kFrame);
    canvas.FillRect(frame.right, frame.top, frame.right + 1, frame.bottom + 1, kFrame);

    for (std::size_t k = 0; k < x_ticks.major.size(); ++k) {
        const int x = static_cast<int>(std::lround(frame.PixelX(x_ticks.major[k])));
        canvas.FillRect(x, frame.bottom + 1, x + 1, frame.bottom + 1 + kTickLength, kFrame);
        const int w = detail::TextWidth(x_ticks.labels[k], detail::kTextScale);
        detail::DrawText(canvas, x - w / 2, frame.bottom + kTickLength + 4, x_ticks.labels[k],
                         detail::kTextScale, detail::kInk);
    }
    for (std::size_t k = 0; k < y_ticks.major.size(); ++k) {
        const int y = static_cast<int>(std::lround(frame.PixelY(y_ticks.major[k])));
        canvas.FillRect(frame.left - kTickLength, y, frame.left, y + 1, kFrame);
        const int w = detail::TextWidth(y_ticks.labels[k], detail::kTextScale);
        detail::DrawText(canvas, frame.left - kTickLength - 4 - w, y - text_h / 2,
                         y_ticks.labels[k], detail::kTextScale, detail::kInk);
    }
    for (const double t : y_ticks.minor) {
        const int y = static_cast<int>(std::lround(frame.PixelY(t)));
        canvas.FillRect(frame.left - 3, y, frame.left, y + 1, kFrame);
    }

    // Plot area minus its frame: lines never paint over the axes.
    PlotFrame clip = frame;
    clip.left += 1;
    clip.top += 1;
    clip.right -= 1;
    clip.bottom -= 1;
    for (std::size_t s = 0; s < series.size(); ++s) {
        const PlotSeries& ser = series[s];
        const PlotColour c = SeriesColour(s);
        const Rgb colour{c[0], c[1], c[2]};
        std::vector<DrawPoint> points(ser.x.size());
        for (std::size_t k = 0; k < ser.x.size(); ++k) {
            DrawPoint& p = points[k];
            p.valid = std::isfinite(ser.x[k]) && std::isfinite(ser.y[k]);
            if (!p.valid) continue;
            p.pinned = log_y && ser.y[k] <= 0.0;
            p.px = frame.PixelX(ser.x[k]);
            p.py = p.pinned ? frame.bottom : frame.PixelY(ser.y[k]);
        }
        for (std::size_t k = 1; k < points.size(); ++k) {
            if (!points[k - 1].valid || !points[k].valid) continue;
            const bool dashed =
                ser.style == LineStyle::kDashed || points[k - 1].pinned || points[k].pinned;
            Line(canvas, points[k - 1], points[k], dashed, clip, colour);
        }
        if (ser.markers) {
            for (const DrawPoint& p : points) {
                if (p.valid) Disc(canvas, p.px, p.py, p.pinned, colour);
            }
        }
    }

    // Legend: a line sample (with its dash style and marker) and the name, one row per series.
    const int legend_x = frame.right + 20;
    for (std::size_t s = 0; s < series.size(); ++s) {
        const PlotColour c = SeriesColour(s);
        const Rgb colour{c[0], c[1], c[2]};
        const int y = frame.top + 4 + static_cast<int>(s) * (text_h + 10);
        PlotFrame whole;
        whole.right = options.width_px - 1;
        whole.bottom = options.height_px - 1;
        DrawPoint a{true, false, static_cast<double>(legend_x), y + text_h / 2.0};
        DrawPoint b{true, false, static_cast<double>(legend_x + kLegendSample - 6), a.py};
        Line(canvas, a, b, series[s].style == LineStyle::kDashed, whole, colour);
        if (series[s].markers) Disc(canvas, (a.px + b.px) / 2, a.py, false, colour);
        detail::DrawText(canvas, legend_x + kLegendSample, y, series[s].name, detail::kTextScale,
                         detail::kInk);
    }

    if (!options.title.empty()) {
        const int w = detail::TextWidth(options.title, detail::kTextScale);
        detail::DrawText(canvas, std::max(detail::kMargin, (options.width_px - w) / 2),
                         detail::kMargin, options.title, detail::kTextScale, detail::kInk);
    }
    if (!options.y_label.empty()) {
        detail::DrawText(canvas, detail::kMargin, frame.top - text_h / 2 - 8 - text_h,
                         options.y_label, detail::kTextScale, detail::kInk);
    }
    const int below_ticks = frame.bottom + kTickLength + 6 + text_h + 10;
    if (!options.x_label.empty()) {
        const int w = detail::TextWidth(options.x_label, detail::kTextScale);
        detail::DrawText(canvas, (frame.left + frame.right - w) / 2, below_ticks, options.x_label,
                         detail::kTextScale, detail::kInk);
    }
    if (any_pinned) {
        const int y = below_ticks + (options.x_label.empty() ? 0 : text_h + 10);
        detail::DrawText(canvas, detail::kMargin, y, note, detail::kTextScale, detail::kInk);
    }

    detail::WriteCanvasPng(path, canvas);
    return frame;
}

}  // namespace pipewall
