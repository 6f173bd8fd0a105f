#pragma once

#include <limits>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// A rectangular piece of one map layer: rows along x (ascending), columns along θ (ascending),
/// row-major, NaN = no data. Unlike a MapGrid it need not span the full turn.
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

/// The pixels of `values` (one layer on `grid`) whose centres lie in [x_min, x_max] ×
/// [theta_min, theta_max] (mm, radians; 0 <= theta_min < theta_max <= 2π, the window does not
/// wrap through θ = 0). Throws InputError when `values` does not match the grid or no pixel centre
/// lies in the window, ConfigError for an empty or out-of-range window.
MapPatch CropMap(const MapGrid& grid, const std::vector<float>& values, double x_min, double x_max,
                 double theta_min, double theta_max);

/// Captions, panel size and colour scale of a mosaic.
struct MosaicOptions {
    std::string title;
    /// One caption per row (left of the row) and per column (above the top row).
    std::vector<std::string> row_captions;
    std::vector<std::string> column_captions;
    /// Size of every panel, px, >= 16 each: all patches are shown at the same size.
    int panel_width_px = 240;
    int panel_height_px = 160;
    /// Shared colour-scale range; NaN = min / max of every panel's finite values (for the
    /// diverging map ±max |value|). Values outside are clamped.
    double value_min = std::numeric_limits<double>::quiet_NaN();
    double value_max = std::numeric_limits<double>::quiet_NaN();
    /// Title of the colour bar.
    std::string label = "thickness [mm]";
    /// Diverging blue-white-red map centred on 0 instead of viridis.
    bool diverging = false;
    /// One line of text under the mosaic (e.g. the window and the orientation).
    std::string footnote;

    /// Throws ConfigError (`mosaic: <key> ..., got <value>`) for panels below 16 px or
    /// value_min > value_max.
    void Validate() const;
};

/// Where WriteMosaicPng put the panels, px (y grows downward).
struct MosaicFrame {
    /// Top-left pixel of panel (0, 0) and the distance between neighbouring panels' corners.
    int left = 0;
    int top = 0;
    int pitch_x = 0;
    int pitch_y = 0;

    /// Top-left pixel column / row of the panel in row r, column c.
    int PanelX(int c) const { return left + c * pitch_x; }
    int PanelY(int r) const { return top + r * pitch_y; }
};

/// Draws `panels` (rows of patches, every row as long as `column_captions`) as one 8-bit RGB PNG,
/// atomically: each patch is resampled to the panel size by nearest neighbour (so voxel blocks,
/// banding and missing pixels stay visible rather than being smoothed away), θ across and x down
/// as in WriteMapPng, NaN in the map module's no-data grey, an empty patch as a blank panel with
/// a cross, the captions, and one colour bar with tick labels for the whole mosaic (same colour
/// maps as WriteMapPng). Throws InputError when the panel rows do not match the captions or a
/// patch's values do not match its size, ConfigError from Validate(), IoError naming the file.
/// Returns the panel layout.
MosaicFrame WriteMosaicPng(const std::string& path,
                           const std::vector<std::vector<MapPatch>>& panels,
                           const MosaicOptions& options);

}  // namespace pipewall
