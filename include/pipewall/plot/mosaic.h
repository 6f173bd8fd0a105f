#pragma once

#include <limits>
#include <string>
#include <vector>

#include "pipewall/plot/map_figure.h"

namespace pipewall {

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
    FigureFormat format = FigureFormat::kPng;

    /// Throws ConfigError (`mosaic: <key> ..., got <value>`) for panels below 16 px or
    /// value_min > value_max.
    void Validate() const;
};

/// Where WriteMosaic put the panels, px (y grows downward).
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

/// Draws `panels` (rows of patches, every row as long as `column_captions`) as one figure in
/// `options.format` with PLplot, atomically: each patch fills its panel (nearest neighbour, so
/// voxel blocks, banding and missing pixels stay visible rather than being smoothed away), θ
/// across and x down, NaN in kNoDataColour, an empty patch as a blank panel with a cross, the
/// captions, and one colour bar with ticks for the whole mosaic (the colour maps of
/// WriteMapFigure). Throws InputError when the panel rows do not match the captions or a patch's
/// values do not match its size, ConfigError from Validate(), IoError naming the file. Returns
/// the panel layout.
MosaicFrame WriteMosaic(const std::string& path, const std::vector<std::vector<MapPatch>>& panels,
                        const MosaicOptions& options);

}  // namespace pipewall
