#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "plot/detail/plot_stream.h"

namespace pipewall::detail {

/// Map drawing shared by the map figure and the mosaic; world coordinates are those of the
/// current viewport. Rows of `values` run along world x, columns along world y.

/// Loads viridis (or the diverging map) as PLplot's continuous colour map.
void SetColourMap(bool diverging);

/// Draws the rows × cols cells over the viewport [x0, x1] × [y0, y1]: the finite values clamped
/// to [lo, hi] and coloured by the continuous colour map SetColourMap(diverging) loaded, the
/// others in the no-data grey.
void DrawLayer(const PlotStream& stream, int rows, int cols, const std::vector<double>& values,
               double x0, double x1, double y0, double y1, double lo, double hi, bool diverging);

/// Hatches the cells flagged 1 in the current colour: diagonal lines a few pixels apart, for
/// cells of `cell_px` pixels on screen.
void HatchFlagged(int rows, int cols, const std::vector<std::uint8_t>& flags, double x0,
                  double x1, double y0, double y1, double cell_px);

/// A vertical colour bar in the pixel rectangle, lo at the bottom, with ticks and numbers on
/// its right and `label` beside them.
void DrawColourBar(const PlotStream& stream, double left, double top, double right, double bottom,
                   double lo, double hi, const std::string& label);

/// Legend swatches below a colour bar, from pixel (left, top) down: "no data" in grey, and with
/// `with_filled` a hatched sample labelled "hole-filled".
void DrawSwatches(const PlotStream& stream, double left, double top, bool with_filled,
                  bool diverging);

}  // namespace pipewall::detail
