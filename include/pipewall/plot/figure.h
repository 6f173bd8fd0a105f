#pragma once

#include <array>
#include <cstdint>
#include <string>

namespace pipewall {

/// An 8-bit RGB colour.
using PlotColour = std::array<std::uint8_t, 3>;

/// File format of a figure. PNG is anti-aliased raster at the requested pixel size; SVG and PDF
/// are vector pages of the same size in points (1/72 in), for papers.
enum class FigureFormat {
    kPng,
    kSvg,
    kPdf,
};

/// ".png", ".svg" or ".pdf".
std::string FigureExtension(FigureFormat format);

/// Colour of no-data pixels in map figures: neither colour map below produces a neutral mid-grey
/// (viridis is never grey, the diverging map is grey only near white at its centre).
constexpr PlotColour kNoDataColour{0x80, 0x80, 0x80};

/// Sequential viridis (van der Walt & Smith, matplotlib), t in [0, 1] (clamped).
PlotColour Viridis(double t);

/// Diverging blue-white-red map (ColorBrewer RdBu), t in [0, 1] (clamped), near-white at 0.5.
PlotColour Diverging(double t);

}  // namespace pipewall
