#include <algorithm>
#include <cmath>

#include "pipewall/error.h"
#include "pipewall/plot/figure.h"
#include "plot/detail/colour_range.h"

namespace pipewall {
namespace {

std::uint8_t ToByte(double v) {
    return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

}  // namespace

std::string FigureExtension(FigureFormat format) {
    switch (format) {
        case FigureFormat::kSvg:
            return ".svg";
        case FigureFormat::kPdf:
            return ".pdf";
        case FigureFormat::kPng:
            break;
    }
    return ".png";
}

PlotColour Viridis(double t) {
    t = std::clamp(t, 0.0, 1.0);
    // Degree-6 polynomial fit of the 256-entry viridis table per channel (off by a few 1/255
    // steps at most, e.g. #470155 instead of #440154 at t = 0), so that no table is embedded.
    static constexpr double kC[7][3] = {
        {0.2777273272234177, 0.005407344544966578, 0.3340998053353061},
        {0.1050930431085774, 1.404613529898575, 1.384590162594685},
        {-0.3308618287255563, 0.214847559468213, 0.09509516302823659},
        {-4.634230498983486, -5.799100973351585, -19.33244095627987},
        {6.228269936347081, 14.17993336680509, 56.69055260068105},
        {4.776384997670288, -13.74514537774601, -65.35303263337234},
        {-5.435455855934631, 4.645852612178535, 26.3124352495832}};
    PlotColour rgb{};
    for (int c = 0; c < 3; ++c) {
        double v = kC[6][c];
        for (int k = 5; k >= 0; --k) v = v * t + kC[k][c];
        rgb[c] = ToByte(v);
    }
    return rgb;
}

PlotColour Diverging(double t) {
    t = std::clamp(t, 0.0, 1.0);
    static constexpr double kAnchors[5][3] = {
        {33, 102, 172}, {146, 197, 222}, {247, 247, 247}, {244, 165, 130}, {178, 24, 43}};
    const double s = t * 4.0;
    const int k = std::min(3, static_cast<int>(s));
    const double f = s - k;
    PlotColour rgb{};
    for (int c = 0; c < 3; ++c) {
        rgb[c] = ToByte(((1.0 - f) * kAnchors[k][c] + f * kAnchors[k + 1][c]) / 255.0);
    }
    return rgb;
}

namespace detail {

std::string FormatPlotNumber(double value) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.15g", value);
    return buffer;
}

void ValueRange::Extend(const std::vector<float>& values) {
    for (const float v : values) {
        if (!std::isfinite(v)) continue;
        lo = std::min(lo, static_cast<double>(v));
        hi = std::max(hi, static_cast<double>(v));
    }
}

ValueRange ResolveColourRange(ValueRange data, bool diverging, double value_min, double value_max,
                              const std::string& where) {
    if (data.lo > data.hi) {  // nothing finite: any range will do
        data.lo = 0.0;
        data.hi = 1.0;
    }
    if (diverging) {
        const double m = std::max(std::abs(data.lo), std::abs(data.hi));
        data.lo = -m;
        data.hi = m;
    }
    ValueRange range;
    range.lo = std::isnan(value_min) ? data.lo : value_min;
    range.hi = std::isnan(value_max) ? data.hi : value_max;
    // Also when only one bound is given and the data lie beyond it.
    if (!std::isfinite(range.lo) || !std::isfinite(range.hi) || range.lo > range.hi) {
        throw ConfigError(where + ": value_min must not exceed value_max, got [" +
                          FormatPlotNumber(range.lo) + ", " + FormatPlotNumber(range.hi) + "]");
    }
    if (range.lo == range.hi) {  // a constant picture still gets a readable scale
        range.lo -= 0.5;
        range.hi += 0.5;
    }
    return range;
}

}  // namespace detail
}  // namespace pipewall
