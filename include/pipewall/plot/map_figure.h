#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/plot/figure.h"

namespace pipewall {

/// A rectangular piece of one map layer: rows along x (ascending), columns along θ (ascending),
/// row-major, NaN = no data. It need not span the full turn.
struct MapPatch {
    /// Axial position of row 0 and the axial step, mm.
    double x_start = 0.0;
    double dx = 1.0;
    /// Angle of column 0 and the angular step, radians.
    double theta_start = 0.0;
    double dtheta = 1.0;
    int rows = 0;
    int cols = 0;
    std::vector<float> values;

    bool empty() const { return rows == 0 || cols == 0; }
};

/// Title, colour scale and size of a map figure.
struct MapFigureOptions {
    /// Printed above the map; empty = none.
    std::string title;
    /// Title of the colour bar, with its unit, e.g. "thickness [mm]".
    std::string label = "thickness [mm]";
    /// Colour-scale range; NaN = taken from the finite data (min and max; for the diverging map
    /// ±max |value|). Values outside are clamped.
    double value_min = std::numeric_limits<double>::quiet_NaN();
    double value_max = std::numeric_limits<double>::quiet_NaN();
    /// Diverging blue-white-red map centred on 0 (difference maps) instead of viridis.
    bool diverging = false;
    /// Longest side of the map area, px (points for SVG/PDF), 100 to 4000; the other side
    /// follows from the patch so that map pixels stay square (one x step as long as one θ
    /// step), but not below a third of the long side.
    int map_long_side_px = 1000;
    FigureFormat format = FigureFormat::kPng;

    /// Throws ConfigError (`map_figure: <key> ..., got <value>`) for map_long_side_px out of
    /// range or value_min > value_max.
    void Validate() const;
};

/// Where WriteMapFigure put things, px (y grows downward), and the colour scale it used.
struct MapFigureFrame {
    int width_px = 0;
    int height_px = 0;
    /// The map area: x (mm) runs from `left` (x of the patch's first row edge) to `right`, θ from
    /// `bottom` (first column edge) up to `top`.
    double left = 0.0;
    double top = 0.0;
    double right = 0.0;
    double bottom = 0.0;
    /// The colour bar: value_min at `bar_bottom`, value_max at `bar_top`.
    double bar_left = 0.0;
    double bar_top = 0.0;
    double bar_right = 0.0;
    double bar_bottom = 0.0;
    double value_min = 0.0;
    double value_max = 1.0;
};

/// Draws `patch` as a map figure with PLplot and writes it in `options.format`, atomically: x
/// in mm along the horizontal axis, θ in degrees up the vertical one, both with ticks and axis
/// titles; viridis (or the diverging map), NaN in kNoDataColour; pixels flagged in `filled`
/// (empty, or one per patch value) hatched in white; and a colour bar with its label and ticks
/// on the right. Maps with more pixels than the map area are block-averaged (finite values
/// only) to about one value per screen pixel first. Throws InputError for an empty patch or
/// sizes that do not match, ConfigError from Validate(), IoError naming the file.
MapFigureFrame WriteMapFigure(const std::string& path, const MapPatch& patch,
                              const std::vector<std::uint8_t>& filled,
                              const MapFigureOptions& options);

}  // namespace pipewall
