#pragma once

#include <string>

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// Writes a map as OpenEXR, float32, one image row per map row (x ascending), atomically.
/// Channels: `thickness` always; `inner_radius`, `outer_radius`, `filled`, `hole_mask` when the map
/// has them. The grid (`pipewall:x_start`, `pipewall:dx`, `pipewall:n_theta`, units "mm") and every
/// `metadata` entry go into the header as `pipewall:<key>` string attributes.
/// Throws IoError naming the file when OpenImageIO fails.
void WriteThicknessExr(const std::string& path, const ThicknessMap& map);

/// Reads a map written by WriteThicknessExr (grid and metadata from the header). Throws IoError
/// naming the file when it cannot be read or lacks the pipewall grid attributes or the thickness
/// channel.
ThicknessMap ReadThicknessExr(const std::string& path);

/// Options for rendering a float layer as a picture.
struct MapImageOptions {
    /// Colour-scale range, mm; both NaN = the finite data's min and max.
    double value_min = std::numeric_limits<double>::quiet_NaN();
    double value_max = std::numeric_limits<double>::quiet_NaN();
    /// Title printed above the colour bar, e.g. "thickness [mm]".
    std::string label = "thickness [mm]";
    /// Diverging colour map centred on 0 (for difference maps) instead of sequential viridis.
    bool diverging = false;
};

/// Renders `values` (grid layout) as an 8-bit RGB PNG: perceptually uniform colour map (viridis,
/// or a blue-white-red diverging map), NaN shown in a distinct grey, filled pixels (when
/// `filled` is non-empty) hatched lighter, and a colour bar with mm tick labels. Written
/// atomically; throws IoError naming the file on failure.
void WriteMapPng(const std::string& path, const MapGrid& grid, const std::vector<float>& values,
                 const std::vector<std::uint8_t>& filled, const MapImageOptions& options);

}  // namespace pipewall
