#pragma once

#include <cairo.h>

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "pipewall/plot/figure.h"

namespace pipewall::detail {

/// A PLplot stream of its own for one figure file (cairo drivers: svgcairo, pdfcairo; PNGs are
/// drawn by extcairo onto an image surface of the stream and encoded by Finish()). PLplot keeps
/// its current stream and error handlers in process globals, so a PlotStream holds one
/// process-wide lock from construction until the drawing ends in Finish(), or until destruction:
/// figures drawn from several threads are drawn one at a time, but a PNG is encoded after the
/// lock is released, beside the next figure's drawing. PLplot calls happen between construction
/// and Finish() only, in the .cpp files of src/plot (the only ones that include <plplot.h>).
class PlotStream {
   public:
    /// Opens `path` for a page of width_px × height_px (pixels for PNG, points for SVG/PDF) on a
    /// white background with the figures' palette. Throws IoError naming `path` when the file
    /// cannot be created.
    PlotStream(const std::string& path, FigureFormat format, int width_px, int height_px);
    PlotStream(const PlotStream&) = delete;
    PlotStream& operator=(const PlotStream&) = delete;
    /// Ends the stream if Finish() was not reached (an exception unwound the drawing).
    ~PlotStream();

    /// Ends the stream and writes the file (a PNG after releasing the lock). Throws IoError
    /// naming the file when PLplot reported an error, the PNG cannot be written or the file is
    /// empty.
    void Finish();

    /// Selects `colour` for the lines, fills and text that follow.
    void SetColour(PlotColour colour) const;

    /// Makes the pixel rectangle [left, right] × [top, bottom] (y grows downward, as in the
    /// picture) the viewport, with world coordinates x0 at its left edge, x1 at its right, y0 at
    /// its bottom and y1 at its top.
    void SetPixelViewport(double left, double top, double right, double bottom, double x0,
                          double x1, double y0, double y1) const;

    /// The whole page as viewport with world coordinates in pixels, y up: world (x, height_px - y)
    /// is pixel (x, y). (Text in a y-down window would be mirrored.)
    void SetPageViewport() const;

    /// True for PNG: the stream draws on a cairo picture of its own, which PaintPixels can paint.
    bool has_picture() const { return context_ != nullptr; }

    /// PNG only (has_picture()): paints `width` × `height` opaque ARGB32 pixels (0xffRRGGBB,
    /// rows top down as in the picture) over the world rectangle [x0, x1] × [y0, y1] of the
    /// current viewport, each as a sharp-edged block: a picture pixel takes the colour of the
    /// block its centre lies in, as PLplot's fills do. Lands in order with PLplot's drawing.
    void PaintPixels(const std::vector<std::uint32_t>& argb, int width, int height, double x0,
                     double x1, double y0, double y1) const;

    int width_px() const { return width_px_; }
    int height_px() const { return height_px_; }

   private:
    std::unique_lock<std::mutex> lock_;
    std::string path_;
    /// PNG only: the picture extcairo draws on, and its drawing context.
    cairo_surface_t* surface_ = nullptr;
    cairo_t* context_ = nullptr;
    int width_px_ = 0;
    int height_px_ = 0;
    bool open_ = false;
};

}  // namespace pipewall::detail
