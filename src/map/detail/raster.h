#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "map/detail/colormap.h"

namespace pipewall::detail {

/// House style of the figures (map pictures, line plots, mosaics): paper, ink, text scale, outer
/// margin, px.
constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kInk{20, 20, 20};
constexpr int kTextScale = 2;
constexpr int kMargin = 12;
/// Space between a colour bar and its labels; wide enough that a tick mark never reads as '-'.
constexpr int kTickGap = 12;

/// An 8-bit RGB picture, row-major, top row first.
struct Canvas {
    int width = 0;
    int height = 0;
    std::vector<std::uint8_t> pixels;  ///< width * height * 3

    Canvas(int w, int h, Rgb background);
    /// Sets one pixel; coordinates outside the canvas are ignored.
    void Set(int x, int y, Rgb colour);
    /// Fills the rectangle [x0, x1) x [y0, y1), clipped to the canvas.
    void FillRect(int x0, int y0, int x1, int y1, Rgb colour);
};

/// Width in pixels of `text` drawn with the built-in 5x7 font magnified `scale` times.
int TextWidth(const std::string& text, int scale);
/// Height in pixels of one line of text at `scale`.
inline int TextHeight(int scale) { return 7 * scale; }

/// Draws `text` with its top-left corner at (x, y) in the built-in 5x7 bitmap font (ASCII
/// letters, digits and common punctuation; other characters are drawn as '?'). Built in because
/// OpenImageIO's text rendering needs a font file that a headless system may lack.
void DrawText(Canvas& canvas, int x, int y, const std::string& text, int scale, Rgb colour);

}  // namespace pipewall::detail
