#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/plot/map_figure.h"

namespace pipewall {

/// Writes a map as OpenEXR, float32, one image row per map row (x ascending), atomically.
/// Channels: `thickness` always; `inner_radius`, `outer_radius`, `filled`, `hole_mask`,
/// `normal_thickness`, `sigma` and `provenance` (PixelSource codes) when the map has them. The grid
/// (`pipewall:x_start`, `pipewall:dx`, `pipewall:n_theta`, units "mm") and every `metadata` entry
/// go into the header as `pipewall:<key>` string attributes; x_start and dx are written with 17
/// significant digits so they read back bit-exactly. Masks are stored as 0/1. Throws InputError for
/// layers that do not match the grid, a metadata key named like a grid attribute or `units` other
/// than "mm"; IoError naming the file when OpenEXR fails.
void WriteThicknessExr(const std::string& path, const ThicknessMap& map);

/// Reads a map written by WriteThicknessExr (grid and metadata from the header; `metadata`
/// always holds units = "mm"). Throws IoError naming the file when it cannot be read (missing,
/// truncated, not EXR), lacks the pipewall grid attributes or the thickness channel, when a
/// provenance value is not a PixelSource code, or when its header claims a map that would need
/// more than `memory_limit_gib` to read (NaN: the default of MemoryLimitBytes), checked before
/// anything is allocated.
ThicknessMap ReadThicknessExr(const std::string& path,
                              double memory_limit_gib = std::numeric_limits<double>::quiet_NaN());

/// A grid-layout layer as the plot module's map patch (rows x from x_start, columns θ).
MapPatch MapPatchOf(const MapGrid& grid, const std::vector<float>& values);

/// Options for rendering a float layer as a picture.
struct MapImageOptions {
    /// Colour-scale range, mm; NaN = taken from the finite data (min and max; for the diverging
    /// map ±max |value|). Values outside are clamped.
    double value_min = std::numeric_limits<double>::quiet_NaN();
    double value_max = std::numeric_limits<double>::quiet_NaN();
    /// Title of the colour bar, with its unit, e.g. "thickness [mm]".
    std::string label = "thickness [mm]";
    /// Printed above the map; empty = none.
    std::string title;
    /// Diverging colour map centred on 0 (for difference maps) instead of sequential viridis.
    bool diverging = false;
};

/// Renders `values` (grid layout) as a PNG map figure (WriteMapFigure of the plot module): x in
/// mm across, θ in degrees up, with ticks; viridis or the blue-white-red diverging map, NaN in a
/// distinct grey, filled pixels (when `filled` is non-empty) hatched, and a colour bar with
/// `label`. Map pixels stay square (unless the map is over 3 times longer than wide), about 1000 px
/// on the long side, block-averaged (finite values only) when the map has more. Written atomically;
/// throws InputError when the sizes do not match the grid, ConfigError when value_min >
/// value_max, IoError naming the file on failure.
void WriteMapPng(const std::string& path, const MapGrid& grid, const std::vector<float>& values,
                 const std::vector<std::uint8_t>& filled, const MapImageOptions& options);

}  // namespace pipewall
