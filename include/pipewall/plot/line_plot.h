#pragma once

#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/plot/figure.h"

namespace pipewall {

/// How a series' line is drawn.
enum class LineStyle {
    kSolid,
    kDashed,  ///< 8 px on, 6 px off; for reference lines
};

/// Scale of the y axis.
enum class AxisScale {
    kLinear,
    kLog10,  ///< decades labelled, minor ticks at 2..9; see WriteLinePlot for values <= 0
};

/// One named curve: points (x[k], y[k]) joined in the given order. Non-finite values are gaps:
/// the point is not drawn and the line breaks there.
struct PlotSeries {
    /// Legend text, UTF-8.
    std::string name;
    std::vector<double> x;
    std::vector<double> y;
    LineStyle style = LineStyle::kSolid;
    /// Draw a disc of 9 px diameter at each point.
    bool markers = true;
};

/// Layout and axes of a line chart.
struct LinePlotOptions {
    std::string title;
    /// Axis titles, UTF-8; the y title runs vertically beside the y axis.
    std::string x_label;
    std::string y_label;
    AxisScale y_scale = AxisScale::kLinear;
    /// Draw x decreasing from left to right (the paper plots against decreasing voxel size).
    bool reverse_x = false;
    /// Picture size, px (points for SVG and PDF); at least 320 × 240.
    int width_px = 900;
    int height_px = 560;
    FigureFormat format = FigureFormat::kPng;
    /// Axis ranges. NaN = from the data: x spans the data with 3 % padding; a linear y spans the
    /// data (and 0 when `y_include_zero`) with 5 % padding; a log y spans whole decades around the
    /// positive data. Explicit ranges need min < max (and min > 0 on a log axis).
    double x_min = std::numeric_limits<double>::quiet_NaN();
    double x_max = std::numeric_limits<double>::quiet_NaN();
    double y_min = std::numeric_limits<double>::quiet_NaN();
    double y_max = std::numeric_limits<double>::quiet_NaN();
    /// Linear axis only: stretch the automatic y range to include 0.
    bool y_include_zero = true;

    /// Throws ConfigError (`line_plot: <key> ..., got <value>`) for a picture below 320 × 240,
    /// min >= max on an explicit axis range, or a non-positive explicit y_min on a log axis.
    void Validate() const;
};

/// Where a chart put its data: the plot area in pixels and the axis ranges it used, so that
/// callers (and tests) can locate a data point in the picture.
struct PlotFrame {
    /// Plot area, px: columns left..right and rows top..bottom (inclusive); y grows downward.
    int left = 0;
    int top = 0;
    int right = 0;
    int bottom = 0;
    /// Axis ranges as drawn (after padding and rounding to decades on a log axis).
    double x_min = 0.0;
    double x_max = 1.0;
    double y_min = 0.0;
    double y_max = 1.0;
    AxisScale y_scale = AxisScale::kLinear;
    bool reverse_x = false;

    /// Pixel column of abscissa x (fractional; outside [left, right] when x is off the axis).
    double PixelX(double x) const;
    /// Pixel row of ordinate y; on a log axis y must be > 0 (else the bottom row is returned).
    double PixelY(double y) const;
};

/// Colour of the k-th series of a chart: an 8-colour qualitative palette (blue, orange, green,
/// red, purple, brown, pink, grey after Tableau 10), repeating after 8.
PlotColour SeriesColour(std::size_t k);

/// Draws the series as a line chart with PLplot (cairo drivers) and writes it in
/// `options.format`, width_px × height_px, atomically: white background, light grid at the major
/// ticks, ticks labelled by PLplot (large values with a common ×10ⁿ factor at the axis end), the
/// title at the top, the axis titles, and a legend to the right of the plot area in series order
/// (SeriesColour(k) for series k). Lines are 2 px wide, anti-aliased, and clipped to the plot
/// area.
///
/// Log axis and values <= 0: they have no place on the axis, but a zero count is data (e.g. "no
/// ray missed"), so such a point is pinned to the bottom edge of the plot area and drawn as a
/// hollow ring, the line runs to it dashed, and a note under the chart says so. They do not
/// influence the automatic y range.
///
/// Returns the frame used. Throws InputError when `series` is empty, a series' x and y differ in
/// length (naming the series) or no series has a finite point; ConfigError from Validate();
/// IoError naming the file when it cannot be written.
PlotFrame WriteLinePlot(const std::string& path, const std::vector<PlotSeries>& series,
                        const LinePlotOptions& options);

}  // namespace pipewall
