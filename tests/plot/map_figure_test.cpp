#include "pipewall/plot/map_figure.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"
#include "plot/plot_test_support.h"

namespace pipewall {
namespace {

using test::Png;
using test::DecodedSvgText;
using test::ReadPng;
using test::TempDir;

constexpr double kDeg = M_PI / 180.0;

std::array<int, 3> Rgb(const PlotColour& c) { return {c[0], c[1], c[2]}; }

bool Near(const std::array<int, 3>& a, const std::array<int, 3>& b, int tolerance) {
    for (int c = 0; c < 3; ++c) {
        if (std::abs(a[c] - b[c]) > tolerance) return false;
    }
    return true;
}

// 40 rows at x = 0.25, 0.75, ... 19.75 mm, 72 columns at θ = 0°, 5°, ... 355°; the wall thins
// from 6 mm at x = 0 to 4 mm at x = 20 mm, with a pit of 2 mm and a no-data patch.
struct Sample {
    MapPatch patch;
    std::vector<std::uint8_t> filled;

    Sample() {
        patch.x_start = 0.25;
        patch.dx = 0.5;
        patch.theta_start = 0.0;
        patch.dtheta = 5.0 * kDeg;
        patch.rows = 40;
        patch.cols = 72;
        patch.values.resize(40 * 72);
        filled.assign(patch.values.size(), 0);
        for (int i = 0; i < 40; ++i) {
            for (int j = 0; j < 72; ++j) {
                float& v = patch.values[i * 72 + j];
                v = static_cast<float>(6.0 - 0.1 * (i + 0.5));
                if (i >= 10 && i < 14 && j >= 20 && j < 26) v = 2.0f;  // x 5-7 mm, θ 100-125°
                if (i >= 30 && i < 34 && j >= 50 && j < 56) v = NAN;   // x 15-17 mm, θ 250-275°
                if (i >= 20 && i < 28 && j >= 4 && j < 16) filled[i * 72 + j] = 1;
            }
        }
    }
};

// The pixel where (x mm, θ deg) lands.
std::array<int, 3> At(const Png& png, const MapFigureFrame& f, double x, double theta_deg) {
    const double x0 = -0.0;
    const double x1 = 20.0;
    const double t0 = -2.5;
    const double t1 = 357.5;
    const double px = f.left + (x - x0) / (x1 - x0) * (f.right - f.left);
    const double py = f.bottom - (theta_deg - t0) / (t1 - t0) * (f.bottom - f.top);
    return png.At(static_cast<int>(px), static_cast<int>(py));
}

TEST(MapFigure, PutsEachValueAtItsXAndThetaInItsColour) {
    TempDir dir("map_figure");
    const Sample s;
    const std::string path = dir.File("map.png");
    const MapFigureFrame frame = WriteMapFigure(path, s.patch, s.filled, MapFigureOptions{});
    EXPECT_EQ(dir.EntryCount(), 1u);
    const Png png = ReadPng(path);
    EXPECT_EQ(png.width, frame.width_px);
    EXPECT_EQ(png.height, frame.height_px);
    // The colour scale spans the data: the pit's 2 mm to the thickest row's 5.95 mm.
    EXPECT_DOUBLE_EQ(frame.value_min, 2.0);
    EXPECT_NEAR(frame.value_max, 5.95, 1e-6);
    // x runs across: 40 rows against 72 columns keep square pixels, 1000 px on the long side.
    EXPECT_NEAR(frame.right - frame.left, 1000.0 * 40 / 72, 1.0);
    EXPECT_NEAR(frame.bottom - frame.top, 1000.0, 1.0);
    const auto colour = [&](double v) {
        return Rgb(Viridis((v - frame.value_min) / (frame.value_max - frame.value_min)));
    };
    EXPECT_TRUE(Near(At(png, frame, 6.0, 112.0), colour(2.0), 3));  // the pit
    // Rows at x = 1.25 mm and 18.75 mm, away from the features.
    EXPECT_TRUE(Near(At(png, frame, 1.25, 300.0), colour(6.0 - 0.1 * 2.5), 3));
    EXPECT_TRUE(Near(At(png, frame, 18.75, 30.0), colour(6.0 - 0.1 * 37.5), 3));
    EXPECT_EQ(At(png, frame, 16.0, 262.0), Rgb(kNoDataColour));
    // The hole-filled block is hatched: light (anti-aliased white) lines over the map's colour,
    // whose red channel is below 60 there.
    int white = 0;
    int coloured = 0;
    for (double x = 10.2; x < 13.8; x += 0.1) {
        for (double t = 20.0; t < 75.0; t += 1.0) {
            const auto c = At(png, frame, x, t);
            white += c[0] > 150 && c[1] > 150;
            coloured += Near(c, colour(6.0 - 0.1 * (std::floor(x / 0.5) + 0.5)), 3);
        }
    }
    EXPECT_GT(white, 10);
    EXPECT_GT(coloured, 500);
    // and not beside it.
    for (double t = 20.0; t < 75.0; t += 1.0) {
        EXPECT_TRUE(Near(At(png, frame, 8.0, t), colour(6.0 - 0.1 * 16.5), 3)) << t;
    }
    // The colour bar runs from the bottom of the scale to its top.
    const int bar_x = static_cast<int>(0.5 * (frame.bar_left + frame.bar_right));
    EXPECT_TRUE(Near(png.At(bar_x, static_cast<int>(frame.bar_bottom) - 2), colour(2.0), 6));
    EXPECT_TRUE(Near(png.At(bar_x, static_cast<int>(frame.bar_top) + 2), colour(5.95), 6));
    EXPECT_TRUE(Near(png.At(bar_x, static_cast<int>(0.5 * (frame.bar_top + frame.bar_bottom))),
                     colour(0.5 * (2.0 + 5.95)), 6));
}

// Every picture pixel of the map shows the cell its centre lies in: cells of 13.9 px, edges
// between pixels, a value pattern that changes from each cell to the next and no-data cells.
// Pixels whose centres lie within 0.1 px of a cell edge, and those within 20 px of the frame
// (its ticks), are left out.
TEST(MapFigure, EveryPixelShowsTheCellItsCentreLiesIn) {
    TempDir dir("map_figure");
    Sample s;
    for (int i = 0; i < 40; ++i) {
        for (int j = 0; j < 72; ++j) {
            const int v = (i * 7 + j * 13) % 50;
            s.patch.values[i * 72 + j] = v == 3 ? NAN : static_cast<float>(v);
        }
    }
    const std::string path = dir.File("cells.png");
    const MapFigureFrame frame = WriteMapFigure(path, s.patch, {}, MapFigureOptions{});
    ASSERT_EQ(frame.value_min, 0.0);
    ASSERT_EQ(frame.value_max, 49.0);
    const Png png = ReadPng(path);
    const double cell_w = (frame.right - frame.left) / 40;
    const double cell_h = (frame.bottom - frame.top) / 72;
    const auto cell_of = [](double at, double size, int& cell) {
        cell = static_cast<int>(std::floor(at / size));
        const double from_edge = std::min(at - cell * size, (cell + 1) * size - at);
        return from_edge > 0.1;
    };
    int checked = 0;
    for (int y = static_cast<int>(frame.top) + 20; y < frame.bottom - 20; ++y) {
        for (int x = static_cast<int>(frame.left) + 20; x < frame.right - 20; ++x) {
            int i = 0;
            int j = 0;
            if (!cell_of(x + 0.5 - frame.left, cell_w, i) ||
                !cell_of(frame.bottom - (y + 0.5), cell_h, j)) {
                continue;
            }
            const float v = s.patch.values[i * 72 + j];
            const auto expected = std::isfinite(v) ? Rgb(Viridis(v / 49.0)) : Rgb(kNoDataColour);
            ASSERT_TRUE(Near(png.At(x, y), expected, 3))
                << "pixel " << x << ", " << y << " in cell " << i << ", " << j << ": "
                << testing::PrintToString(png.At(x, y));
            ++checked;
        }
    }
    EXPECT_GT(checked, 470000);  // of 516 x 960 pixels
}

TEST(MapFigure, DivergingMapIsCentredOnZeroAndLargeMapsAreAveraged) {
    TempDir dir("map_figure");
    MapPatch patch;
    patch.dx = 0.5;
    patch.dtheta = 2.0 * M_PI / 3000;
    patch.rows = 2500;
    patch.cols = 3000;
    patch.values.assign(static_cast<std::size_t>(patch.rows) * patch.cols, -1.0f);
    for (std::size_t p = 0; p < patch.values.size() / 2; ++p) patch.values[p] = 0.5f;
    MapFigureOptions options;
    options.diverging = true;
    options.label = "B - A [mm]";
    const std::string path = dir.File("diff.png");
    const MapFigureFrame frame = WriteMapFigure(path, patch, {}, options);
    EXPECT_DOUBLE_EQ(frame.value_min, -1.0);
    EXPECT_DOUBLE_EQ(frame.value_max, 1.0);
    EXPECT_NEAR(frame.bottom - frame.top, 1000.0, 1.0);
    const Png png = ReadPng(path);
    const int y = static_cast<int>(0.5 * (frame.top + frame.bottom));
    EXPECT_TRUE(Near(png.At(static_cast<int>(frame.left) + 20, y), Rgb(Diverging(0.75)), 3));
    EXPECT_TRUE(Near(png.At(static_cast<int>(frame.right) - 20, y), Rgb(Diverging(0.0)), 3));
}

// A difference map of a few hundredths of a mm: PLplot's default labels would write the colour
// bar's ticks as 4, 2, 0, -2, -4 with their "x10^-2" off the page, so the figure read 100x the
// error. Fixed-point labels say what the colours mean.
TEST(MapFigure, ColourBarLabelsSmallValuesAsTheyAre) {
    TempDir dir("map_figure");
    Sample s;
    for (float& v : s.patch.values) v = std::isfinite(v) ? 0.02f * (v - 4.0f) : v;  // -0.04..0.039
    MapFigureOptions options;
    options.diverging = true;
    options.label = "B - A [mm]";
    options.format = FigureFormat::kSvg;
    const std::string path = dir.File("diff.svg");
    const MapFigureFrame frame = WriteMapFigure(path, s.patch, {}, options);
    ASSERT_NEAR(frame.value_max, 0.04, 1e-6);
    const std::string text = DecodedSvgText(path);
    for (const char* tick : {"0.04", "0.02", "0.00", "-0.02", "-0.04"}) {
        EXPECT_NE(text.find(std::string(">") + tick + "<"), std::string::npos) << tick;
    }
    EXPECT_EQ(text.find(">4<"), std::string::npos);
}

TEST(MapFigure, RejectsMismatchedSizesAndBadOptions) {
    TempDir dir("map_figure");
    const Sample s;
    MapPatch broken = s.patch;
    broken.values.pop_back();
    EXPECT_THROW(WriteMapFigure(dir.File("a.png"), broken, {}, {}), InputError);
    EXPECT_THROW(WriteMapFigure(dir.File("a.png"), s.patch, {1, 0}, {}), InputError);
    EXPECT_THROW(WriteMapFigure(dir.File("a.png"), MapPatch{}, {}, {}), InputError);
    MapFigureOptions options;
    options.value_min = 5.0;
    options.value_max = 1.0;
    EXPECT_THROW(WriteMapFigure(dir.File("b.png"), s.patch, {}, options), ConfigError);
    options = MapFigureOptions{};
    options.map_long_side_px = 10;
    try {
        WriteMapFigure(dir.File("c.png"), s.patch, {}, options);
        ADD_FAILURE() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("map_long_side_px"), std::string::npos) << e.what();
    }
    EXPECT_EQ(dir.EntryCount(), 0u);
}

}  // namespace
}  // namespace pipewall
