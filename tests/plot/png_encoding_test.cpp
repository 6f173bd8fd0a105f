// PNG figures are drawn by PLplot's extcairo device onto PlotStream's own cairo picture and
// encoded with libpng at a faster setting; their pixels must be those of PLplot's pngcairo
// device, which wrote them before.

#include <plplot.h>

#include <cmath>
#include <string>

#include "plot/detail/plot_stream.h"
#include "plot_test_support.h"

namespace pipewall {
namespace {

using test::Png;
using test::ReadPng;
using test::TempDir;

constexpr int kWidth = 640;
constexpr int kHeight = 420;

// Fills, hairlines, thick lines, axes with ticks and anti-aliased text (rotated too), as the
// figures draw them.
void Draw() {
    plvpor(0.12, 0.9, 0.15, 0.88);
    plwind(0.0, 10.0, -1.0, 1.0);
    for (int i = 0; i < 40; ++i) {
        plscol0(2, 6 * i, 255 - 5 * i, (37 * i) % 256);
        plcol0(2);
        const double x0 = 0.25 * i;
        PLFLT xs[] = {x0, x0 + 0.25, x0 + 0.25, x0};
        PLFLT ys[] = {-1.0, -1.0, std::sin(0.3 * i), std::sin(0.3 * i)};
        plfill(4, xs, ys);
    }
    plscol0(1, 20, 20, 20);
    plcol0(1);
    PLFLT lx[200], ly[200];
    for (int k = 0; k < 200; ++k) {
        lx[k] = 0.05 * k;
        ly[k] = 0.8 * std::cos(0.11 * k);
    }
    plwidth(1.0);
    plline(200, lx, ly);
    plwidth(2.5);
    for (int k = 0; k < 200; ++k) ly[k] = -ly[k];
    plline(200, lx, ly);
    plwidth(1.0);
    plbox("bcnst", 0.0, 0, "bcnstv", 0.0, 0);
    plmtex("b", 3.0, 0.5, 0.5, "x [mm]");
    plmtex("l", 4.4, 0.5, 0.5, "θ [°] and a long label");
    plmtex("t", 1.5, 0.0, 0.0, "title: 0.123 mm ±σ");
    plptex(5.0, 0.0, 1.0, 1.0, 0.5, "rotated 45°");
}

// The page PlotStream opens, on PLplot's pngcairo device writing `path` itself.
void DrawWithPngcairo(const std::string& path) {
    PLINT stream = 0;
    plmkstrm(&stream);
    plsdev("pngcairo");
    plsfnam(path.c_str());
    plspage(0.0, 0.0, kWidth, kHeight, 0, 0);
    plscolbg(255, 255, 255);
    plinit();
    pladv(0);
    plschr(0.0, 0.8);
    Draw();
    plend1();
}

TEST(PngEncoding, PixelsAreThoseOfPlplotsPngcairo) {
    const TempDir dir("png_encoding");
    const std::string reference = dir.File("pngcairo.png");
    const std::string ours = dir.File("extcairo.png");
    {
        // PlotStream holds PLplot's lock; the reference is drawn after it is released.
        detail::PlotStream stream(ours, FigureFormat::kPng, kWidth, kHeight);
        Draw();
        stream.Finish();
    }
    DrawWithPngcairo(reference);
    const Png a = ReadPng(reference);
    const Png b = ReadPng(ours);
    ASSERT_EQ(a.width, kWidth);
    ASSERT_EQ(a.height, kHeight);
    EXPECT_EQ(b.width, a.width);
    EXPECT_EQ(b.height, a.height);
    EXPECT_EQ(b.channels, a.channels);
    ASSERT_EQ(b.pixels.size(), a.pixels.size());
    std::size_t differing = 0;
    for (std::size_t k = 0; k < a.pixels.size(); ++k) differing += a.pixels[k] != b.pixels[k];
    EXPECT_EQ(differing, 0u);
    // The drawing is not blank: the text and the fills left many colours.
    std::size_t non_white = 0;
    for (std::size_t k = 0; k < a.pixels.size(); ++k) non_white += a.pixels[k] != 255;
    EXPECT_GT(non_white, a.pixels.size() / 4);
}

}  // namespace
}  // namespace pipewall
