#include "pipewall/plot/line_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include "pipewall/error.h"
#include "plot/plot_test_support.h"

namespace pipewall {
namespace {

using test::Png;
using test::DecodedSvgText;
using test::ReadPng;
using test::ReadText;
using test::TempDir;

std::array<int, 3> Colour(std::size_t k) {
    const PlotColour c = SeriesColour(k);
    return {c[0], c[1], c[2]};
}

std::array<int, 3> PixelAt(const Png& png, double x, double y) {
    return png.At(static_cast<int>(std::lround(x)), static_cast<int>(std::lround(y)));
}

constexpr std::array<int, 3> kWhite{255, 255, 255};

// Lines are anti-aliased: along a line's centre the colour is within a few steps of the series'.
bool Near(const std::array<int, 3>& a, const std::array<int, 3>& b, int tolerance = 16) {
    for (int c = 0; c < 3; ++c) {
        if (std::abs(a[c] - b[c]) > tolerance) return false;
    }
    return true;
}

TEST(LinePlot, WritesRequestedSizeWithEachSeriesAtItsData) {
    TempDir dir("plot");
    PlotSeries a{"raw", {0.6, 1.0, 2.0, 3.0}, {100.0, 900.0, 400.0, 250.0}};
    PlotSeries b{"upsampled", {0.6, 1.0, 2.0, 3.0}, {1500.0, 1200.0, 700.0, 500.0}};
    LinePlotOptions options;
    options.title = "occupied voxels";
    options.x_label = "voxel resolution v [mm]";
    options.y_label = "leaf count";
    options.width_px = 700;
    options.height_px = 450;
    const std::string path = dir.File("plot.png");
    const PlotFrame frame = WriteLinePlot(path, {a, b}, options);
    EXPECT_EQ(dir.EntryCount(), 1u);  // no temporary left behind

    const Png png = ReadPng(path);
    EXPECT_EQ(png.width, 700);
    EXPECT_EQ(png.height, 450);
    EXPECT_EQ(png.channels, 3);
    // The automatic ranges hold every point and start at 0 for these positive values.
    EXPECT_EQ(frame.y_min, 0.0);
    EXPECT_GE(frame.y_max, 1500.0);
    EXPECT_LT(frame.x_min, 0.6);
    EXPECT_GT(frame.x_max, 3.0);
    for (std::size_t k = 0; k < a.x.size(); ++k) {
        EXPECT_EQ(PixelAt(png, frame.PixelX(a.x[k]), frame.PixelY(a.y[k])), Colour(0)) << k;
        EXPECT_EQ(PixelAt(png, frame.PixelX(b.x[k]), frame.PixelY(b.y[k])), Colour(1)) << k;
    }
    // Solid lines join the points: the middle of a segment has the series' colour.
    const double mx = frame.PixelX(0.5 * (1.0 + 2.0));
    const double my = frame.PixelY(0.5 * (900.0 + 400.0));
    EXPECT_TRUE(Near(PixelAt(png, mx, my), Colour(0)));
    // Away from the lines the plot area is background (white or a light grid line).
    const std::array<int, 3> empty = PixelAt(png, frame.PixelX(2.5), frame.PixelY(1400.0));
    EXPECT_GE(empty[0], 220);
    EXPECT_EQ(empty[0], empty[1]);
    // The corners of the picture are white margin.
    EXPECT_EQ(png.At(0, 0), kWhite);
    EXPECT_EQ(png.At(699, 449), kWhite);
}

TEST(LinePlot, ReversedAxisPutsTheLargestAbscissaOnTheLeft) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.reverse_x = true;
    const PlotFrame frame =
        WriteLinePlot(dir.File("r.png"), {PlotSeries{"s", {0.6, 3.0}, {1.0, 2.0}}}, options);
    EXPECT_LT(frame.PixelX(3.0), frame.PixelX(0.6));
    EXPECT_NEAR(frame.PixelX(frame.x_max), frame.left, 1e-9);
    EXPECT_NEAR(frame.PixelX(frame.x_min), frame.right, 1e-9);
}

TEST(LinePlot, LogAxisSpansWholeDecadesAroundThePositiveData) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.y_scale = AxisScale::kLog10;
    const std::string path = dir.File("log.png");
    PlotSeries s{"zero rays", {1.0, 2.0, 3.0}, {3.0, 40.0, 4000.0}};
    const PlotFrame frame = WriteLinePlot(path, {s}, options);
    EXPECT_DOUBLE_EQ(frame.y_min, 1.0);
    EXPECT_DOUBLE_EQ(frame.y_max, 10000.0);
    // Equal ratios are equal distances: 10 → 100 spans a quarter of the four decades.
    EXPECT_NEAR(frame.PixelY(10.0) - frame.PixelY(100.0), (frame.bottom - frame.top) / 4.0, 1e-9);
    const Png png = ReadPng(path);
    for (std::size_t k = 0; k < s.x.size(); ++k) {
        EXPECT_EQ(PixelAt(png, frame.PixelX(s.x[k]), frame.PixelY(s.y[k])), Colour(0)) << k;
    }
}

TEST(LinePlot, LogAxisPinsZerosToTheBottomAsHollowRings) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.y_scale = AxisScale::kLog10;
    const std::string path = dir.File("zeros.png");
    PlotSeries s{"zero rays", {1.0, 2.0, 3.0}, {0.0, 10.0, 1000.0}};
    const PlotFrame frame = WriteLinePlot(path, {s}, options);
    // The zero does not pull the range down: it spans the positive values only.
    EXPECT_DOUBLE_EQ(frame.y_min, 10.0);
    EXPECT_DOUBLE_EQ(frame.y_max, 1000.0);
    const Png png = ReadPng(path);
    const double px = frame.PixelX(1.0);
    const double py = frame.bottom;
    // A ring: coloured at its radius, white in the middle.
    EXPECT_EQ(PixelAt(png, px, py), kWhite);
    EXPECT_EQ(PixelAt(png, px + 4, py), Colour(0));
    EXPECT_EQ(PixelAt(png, px - 4, py), Colour(0));
    // The positive points are ordinary discs.
    EXPECT_EQ(PixelAt(png, frame.PixelX(2.0), frame.PixelY(10.0)), Colour(0));
}

TEST(LinePlot, NonFiniteValuesBreakTheLine) {
    TempDir dir("plot");
    const std::string path = dir.File("gap.png");
    PlotSeries s{"gappy", {1.0, 2.0, 3.0}, {1.0, NAN, 3.0}};
    const PlotFrame frame = WriteLinePlot(path, {s}, LinePlotOptions{});
    const Png png = ReadPng(path);
    EXPECT_EQ(PixelAt(png, frame.PixelX(1.0), frame.PixelY(1.0)), Colour(0));
    EXPECT_EQ(PixelAt(png, frame.PixelX(3.0), frame.PixelY(3.0)), Colour(0));
    // No line from the first to the last point across the gap.
    EXPECT_NE(PixelAt(png, frame.PixelX(1.5), frame.PixelY(1.5)), Colour(0));
    EXPECT_NE(PixelAt(png, frame.PixelX(2.5), frame.PixelY(2.5)), Colour(0));
}

TEST(LinePlot, DashedSeriesLeaveGapsAlongTheLine) {
    TempDir dir("plot");
    const std::string path = dir.File("dashed.png");
    PlotSeries s{"reference", {0.0, 10.0}, {5.0, 5.0}, LineStyle::kDashed, false};
    const PlotFrame frame = WriteLinePlot(path, {s}, LinePlotOptions{});
    const Png png = ReadPng(path);
    const int y = static_cast<int>(std::lround(frame.PixelY(5.0)));
    int on = 0;
    int off = 0;
    for (int x = static_cast<int>(frame.PixelX(1.0)); x < frame.PixelX(9.0); ++x) {
        (png.At(x, y) == Colour(0) ? on : off)++;
    }
    // 8 px on, 6 px off.
    EXPECT_NEAR(static_cast<double>(on) / (on + off), 8.0 / 14.0, 0.05);
}

TEST(LinePlot, ExplicitRangesAreUsedAsGiven) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.x_min = 0.0;
    options.x_max = 4.0;
    options.y_min = -1.0;
    options.y_max = 2.0;
    const PlotFrame frame =
        WriteLinePlot(dir.File("e.png"), {PlotSeries{"s", {1.0}, {1.0}}}, options);
    EXPECT_EQ(frame.x_min, 0.0);
    EXPECT_EQ(frame.x_max, 4.0);
    EXPECT_EQ(frame.y_min, -1.0);
    EXPECT_EQ(frame.y_max, 2.0);
}

TEST(LinePlot, RejectsBadInputNamingTheProblem) {
    TempDir dir("plot");
    const std::string path = dir.File("bad.png");
    const PlotSeries ok{"ok", {1.0, 2.0}, {1.0, 2.0}};
    EXPECT_THROW(WriteLinePlot(path, {}, LinePlotOptions{}), InputError);
    try {
        WriteLinePlot(path, {ok, PlotSeries{"lopsided", {1.0, 2.0}, {1.0}}}, LinePlotOptions{});
        ADD_FAILURE() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("lopsided"), std::string::npos) << e.what();
    }
    EXPECT_THROW(WriteLinePlot(path, {PlotSeries{"nan", {NAN}, {1.0}}}, LinePlotOptions{}),
                 InputError);

    LinePlotOptions tiny;
    tiny.width_px = 100;
    try {
        WriteLinePlot(path, {ok}, tiny);
        ADD_FAILURE() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("100 x 560"), std::string::npos) << e.what();
    }
    LinePlotOptions log;
    log.y_scale = AxisScale::kLog10;
    log.y_min = 0.0;
    try {
        WriteLinePlot(path, {ok}, log);
        ADD_FAILURE() << "expected ConfigError";
    } catch (const ConfigError& e) {
        EXPECT_NE(std::string(e.what()).find("y_min"), std::string::npos) << e.what();
    }
    LinePlotOptions inverted;
    inverted.x_min = 3.0;
    inverted.x_max = 1.0;
    EXPECT_THROW(WriteLinePlot(path, {ok}, inverted), ConfigError);
    EXPECT_EQ(dir.EntryCount(), 0u);

    const std::string unwritable = dir.File("missing_dir/plot.png");
    try {
        WriteLinePlot(unwritable, {ok}, LinePlotOptions{});
        ADD_FAILURE() << "expected IoError";
    } catch (const IoError& e) {
        EXPECT_NE(std::string(e.what()).find("missing_dir"), std::string::npos) << e.what();
    }
    EXPECT_EQ(dir.EntryCount(), 0u);
}

TEST(LinePlot, SvgIsWellFormedXmlWithTheLabelsAsText) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.title = "Fig. 6: occupied voxels";
    options.x_label = "voxel resolution v [mm]";
    options.y_label = "leaf count";
    options.format = FigureFormat::kSvg;
    const std::string path = dir.File("plot.svg");
    WriteLinePlot(path, {PlotSeries{"raw & <filtered>", {1.0, 2.0}, {3.0, 4.0}}}, options);
    const std::string svg = ReadText(path);
    EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
    const std::string text = DecodedSvgText(path);
    EXPECT_NE(svg.find("<svg"), std::string::npos);
    // Text stays text (searchable and editable in a paper).
    for (const std::string& label :
         {options.title, options.x_label, options.y_label, std::string("raw & <filtered>")}) {
        EXPECT_NE(text.find(label), std::string::npos) << label;
    }
    // An independent XML parser accepts it (libxml2's xmllint, a test dependency).
    ASSERT_EQ(std::system("command -v xmllint > /dev/null"), 0)
        << "xmllint (Debian libxml2-utils) is needed by this test";
    EXPECT_EQ(std::system(("xmllint --noout '" + path + "'").c_str()), 0);
}

TEST(LinePlot, PdfIsAPdfDocument) {
    TempDir dir("plot");
    LinePlotOptions options;
    options.format = FigureFormat::kPdf;
    const std::string path = dir.File("plot.pdf");
    WriteLinePlot(path, {PlotSeries{"s", {1.0, 2.0}, {3.0, 4.0}}}, options);
    const std::string pdf = ReadText(path);
    EXPECT_EQ(pdf.rfind("%PDF-", 0), 0u);
    EXPECT_NE(pdf.find("%%EOF", pdf.size() - 16), std::string::npos);
}

TEST(LinePlot, FiguresFromManyThreadsAreEachWhole) {
    // PLplot keeps its current stream in a global: concurrent figures must not draw into each
    // other.
    TempDir dir("plot");
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; ++t) {
        threads.emplace_back([&, t] {
            for (int k = 0; k < 3; ++k) {
                LinePlotOptions options;
                options.width_px = 400 + 100 * t;
                options.height_px = 300 + 50 * k;
                WriteLinePlot(dir.File(std::to_string(t) + "_" + std::to_string(k) + ".png"),
                              {PlotSeries{"s", {1.0, 2.0}, {1.0 + t, 2.0 + k}}}, options);
            }
        });
    }
    for (std::thread& thread : threads) thread.join();
    EXPECT_EQ(dir.EntryCount(), 12u);
    for (int t = 0; t < 4; ++t) {
        for (int k = 0; k < 3; ++k) {
            const Png png = ReadPng(dir.File(std::to_string(t) + "_" + std::to_string(k) + ".png"));
            EXPECT_EQ(png.width, 400 + 100 * t);
            EXPECT_EQ(png.height, 300 + 50 * k);
        }
    }
}

}  // namespace
}  // namespace pipewall
