#include "plot/detail/map_drawing.h"

#include <plplot.h>

#include <algorithm>
#include <cmath>

#include "pipewall/plot/figure.h"

namespace pipewall::detail {
namespace {

constexpr PlotColour kInk{20, 20, 20};
constexpr PlotColour kWhite{255, 255, 255};
constexpr int kColourMapSize = 256;
constexpr double kTextHeight = 14.0;
constexpr double kHatchPitch = 5.0;

// PLplot wants a matrix as an array of row pointers.
struct Matrix {
    std::vector<PLFLT> data;
    std::vector<PLFLT*> rows;

    Matrix(int nx, int ny) : data(static_cast<std::size_t>(nx) * ny), rows(nx) {
        for (int i = 0; i < nx; ++i) rows[i] = data.data() + static_cast<std::size_t>(i) * ny;
    }
};

void FillRectangle(double x0, double x1, double y0, double y1) {
    PLFLT x[] = {x0, x1, x1, x0};
    PLFLT y[] = {y0, y0, y1, y1};
    plfill(4, x, y);
}

// Entry k of the continuous colour map.
PlotColour MapColour(int k, bool diverging) {
    const double t = static_cast<double>(k) / (kColourMapSize - 1);
    return diverging ? Diverging(t) : Viridis(t);
}

std::uint32_t Argb(PlotColour c) {
    return 0xff000000u | static_cast<std::uint32_t>(c[0]) << 16 |
           static_cast<std::uint32_t>(c[1]) << 8 | c[2];
}

// The cells as picture pixels, rows of the map across and its columns up (the last column in
// the top row): no data grey, a value the colour-map entry plimagefr gives it (plcol1 takes
// entry floor(t · 256) of the value's place t in [lo, hi], the last one for t = 1).
std::vector<std::uint32_t> CellPixels(int rows, int cols, const std::vector<double>& values,
                                      double lo, double hi, bool diverging) {
    std::uint32_t table[kColourMapSize];
    for (int k = 0; k < kColourMapSize; ++k) table[k] = Argb(MapColour(k, diverging));
    const std::uint32_t no_data = Argb(kNoDataColour);
    std::vector<std::uint32_t> pixels(values.size());
    for (int i = 0; i < rows; ++i) {
        for (int j = 0; j < cols; ++j) {
            const double v = values[static_cast<std::size_t>(i) * cols + j];
            std::uint32_t& pixel = pixels[static_cast<std::size_t>(cols - 1 - j) * rows + i];
            if (!std::isfinite(v)) {
                pixel = no_data;
                continue;
            }
            const double t = (std::clamp(v, lo, hi) - lo) / (hi - lo);
            const int k = static_cast<int>(t * kColourMapSize);
            pixel = table[std::min(k, kColourMapSize - 1)];
        }
    }
    return pixels;
}

}  // namespace

void SetColourMap(bool diverging) {
    PLINT r[kColourMapSize];
    PLINT g[kColourMapSize];
    PLINT b[kColourMapSize];
    for (int k = 0; k < kColourMapSize; ++k) {
        const PlotColour c = MapColour(k, diverging);
        r[k] = c[0];
        g[k] = c[1];
        b[k] = c[2];
    }
    plscmap1n(kColourMapSize);
    plscmap1(r, g, b, kColourMapSize);
}

void DrawLayer(const PlotStream& stream, int rows, int cols, const std::vector<double>& values,
               double x0, double x1, double y0, double y1, double lo, double hi, bool diverging) {
    // On a PNG one picture of the cells: plimagefr fills a polygon per cell through cairo, which
    // took 0.08 of the 0.1 CPU-s of each 111 x 960-cell map figure of a 2 M-point scan.
    if (stream.has_picture()) {
        stream.PaintPixels(CellPixels(rows, cols, values, lo, hi, diverging), rows, cols, x0, x1,
                           y0, y1);
        return;
    }
    stream.SetColour(kNoDataColour);
    FillRectangle(x0, x1, y0, y1);
    // plimagefr leaves cells outside [zmin, zmax] undrawn, so no data goes below lo and shows
    // the grey underneath. It takes the n × m entries as the corners of (n - 1) × (m - 1) cells,
    // each coloured by its lower-left entry: one padding row and column make every value a cell.
    const double below = lo - 1.0 - std::abs(hi - lo);
    Matrix m(rows + 1, cols + 1);
    for (int i = 0; i <= rows; ++i) {
        for (int j = 0; j <= cols; ++j) {
            const double v =
                values[static_cast<std::size_t>(std::min(i, rows - 1)) * cols + std::min(j, cols - 1)];
            m.rows[i][j] = std::isfinite(v) ? std::clamp(v, lo, hi) : below;
        }
    }
    plimagefr(m.rows.data(), rows + 1, cols + 1, x0, x1, y0, y1, lo, hi, lo, hi, nullptr,
              nullptr);
}

void HatchFlagged(int rows, int cols, const std::vector<std::uint8_t>& flags, double x0,
                  double x1, double y0, double y1, double cell_px) {
    // Corner-to-corner diagonals of every spacing-th diagonal of cells join into 45° lines about
    // kHatchPitch px apart.
    const int spacing = std::max(1, static_cast<int>(std::lround(kHatchPitch / cell_px)));
    const double wx = (x1 - x0) / rows;
    const double wy = (y1 - y0) / cols;
    plwidth(1.0);
    for (int i = 0; i < rows; ++i) {
        for (int j = 0; j < cols; ++j) {
            if (!flags[static_cast<std::size_t>(i) * cols + j] || (i - j) % spacing != 0) continue;
            pljoin(x0 + i * wx, y0 + j * wy, x0 + (i + 1) * wx, y0 + (j + 1) * wy);
        }
    }
}

void DrawColourBar(const PlotStream& stream, double left, double top, double right, double bottom,
                   double lo, double hi, const std::string& label) {
    stream.SetPixelViewport(left, top, right, bottom, 0.0, 1.0, lo, hi);
    // Corners of one column of kColourMapSize cells (see DrawLayer).
    Matrix m(2, kColourMapSize + 1);
    for (int k = 0; k <= kColourMapSize; ++k) {
        m.rows[0][k] = m.rows[1][k] = lo + (hi - lo) * (k + 0.5) / kColourMapSize;
    }
    plimagefr(m.rows.data(), 2, kColourMapSize + 1, 0.0, 1.0, lo, hi, lo, hi, lo, hi, nullptr,
              nullptr);
    stream.SetColour(kInk);
    plbox("bc", 0.0, 0, "bcmstvf", 0.0, 0);
    plmtex("r", 5.0, 0.5, 0.5, label.c_str());
}

void DrawSwatches(const PlotStream& stream, double left, double top, bool with_filled,
                  bool diverging) {
    const double side = kTextHeight;
    const double h = stream.height_px();
    stream.SetPageViewport();
    stream.SetColour(kNoDataColour);
    FillRectangle(left, left + side, h - top - side, h - top);
    stream.SetColour(kInk);
    plptex(left + side + 6, h - top - side / 2, 1.0, 0.0, 0.0, "no data");
    if (!with_filled) return;
    const double y = top + side + 8;
    const PlotColour sample = diverging ? Diverging(0.1) : Viridis(0.5);
    stream.SetColour(sample);
    FillRectangle(left, left + side, h - y - side, h - y);
    stream.SetColour(kWhite);
    for (double d = -side; d < side; d += kHatchPitch) {
        const double a = std::max(0.0, d);
        const double b = std::min(side, side + d);
        pljoin(left + a, h - y - side + a - d, left + b, h - y - side + b - d);
    }
    stream.SetColour(kInk);
    plptex(left + side + 6, h - y - side / 2, 1.0, 0.0, 0.0, "hole-filled");
}

}  // namespace pipewall::detail
