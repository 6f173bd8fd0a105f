#include "pipewall/plot/mosaic.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pipewall/error.h"
#include "plot/plot_test_support.h"

namespace pipewall {
namespace {

using test::Png;
using test::ReadPng;
using test::TempDir;

MapPatch Constant(float value, int rows, int cols) {
    MapPatch patch;
    patch.rows = rows;
    patch.cols = cols;
    patch.values.assign(static_cast<std::size_t>(rows) * cols, value);
    return patch;
}

TEST(Mosaic, DrawsEveryPanelAtTheSameSizeOnOneColourScale) {
    TempDir dir("mosaic");
    // Patches of different resolutions: all are shown at the panel size.
    MapPatch stripes = Constant(1.0f, 2, 4);
    for (int c = 0; c < 4; ++c) stripes.values[4 + c] = 3.0f;  // bottom row high
    std::vector<std::vector<MapPatch>> panels = {
        {Constant(1.0f, 3, 5), Constant(3.0f, 30, 50)},
        {Constant(NAN, 7, 7), stripes},
    };
    MosaicOptions options;
    options.title = "mosaic";
    options.row_captions = {"raw", "upsampled"};
    options.column_captions = {"v = 3.0", "v = 0.6"};
    options.panel_width_px = 60;
    options.panel_height_px = 40;
    options.footnote = "x down, theta across";
    const std::string path = dir.File("mosaic.png");
    const MosaicFrame frame = WriteMosaic(path, panels, options);
    EXPECT_EQ(dir.EntryCount(), 1u);
    const Png png = ReadPng(path);
    ASSERT_GT(png.width, frame.PanelX(1) + 60);
    ASSERT_GT(png.height, frame.PanelY(1) + 40);

    const auto centre = [&](int r, int c) {
        return png.At(frame.PanelX(c) + 30, frame.PanelY(r) + 20);
    };
    // The scale runs from 1 (viridis' dark purple) to 3 (its yellow) across all panels.
    const auto low = centre(0, 0);
    const auto high = centre(0, 1);
    EXPECT_LT(low[0], 90);
    EXPECT_LT(low[1], 20);
    EXPECT_GT(low[2], 60);
    EXPECT_GT(high[0], 200);
    EXPECT_GT(high[1], 200);
    EXPECT_LT(high[2], 100);
    EXPECT_EQ(centre(1, 0), (std::array<int, 3>{128, 128, 128}));  // no data
    // Nearest-neighbour resampling keeps the two-row patch's rows as two bands.
    EXPECT_EQ(png.At(frame.PanelX(1) + 30, frame.PanelY(1) + 5), low);
    EXPECT_EQ(png.At(frame.PanelX(1) + 30, frame.PanelY(1) + 35), high);
    // Every pixel of a uniform panel has the same colour (no smoothing at its edges).
    for (int y = 0; y < 40; ++y) {
        for (int x = 0; x < 60; ++x) {
            ASSERT_EQ(png.At(frame.PanelX(1) + x, frame.PanelY(0) + y), high) << x << "," << y;
        }
    }
}

TEST(Mosaic, ExplicitRangeClampsValuesAndEmptyPatchesStayBlank) {
    TempDir dir("mosaic");
    MosaicOptions options;
    options.row_captions = {"r"};
    options.column_captions = {"a", "b", "c"};
    options.value_min = 0.0;
    options.value_max = 10.0;
    const std::string path = dir.File("m.png");
    const MosaicFrame frame =
        WriteMosaic(path, {{Constant(-5.0f, 2, 2), Constant(50.0f, 2, 2), MapPatch{}}}, options);
    const Png png = ReadPng(path);
    const auto at = [&](int c, int dx, int dy) {
        return png.At(frame.PanelX(c) + dx, frame.PanelY(0) + dy);
    };
    const auto below = at(0, 100, 70);
    const auto above = at(1, 100, 70);
    EXPECT_LT(below[1], 20);   // clamped to the bottom of the scale
    EXPECT_GT(above[1], 200);  // clamped to the top
    // The empty patch: white with a light diagonal cross.
    EXPECT_EQ(at(2, 50, 20), (std::array<int, 3>{255, 255, 255}));
}

TEST(Mosaic, RejectsMismatchedCaptionsAndPatches) {
    TempDir dir("mosaic");
    const std::string path = dir.File("bad.png");
    MosaicOptions options;
    options.row_captions = {"r"};
    options.column_captions = {"a", "b"};
    try {
        WriteMosaic(path, {{Constant(1.0f, 2, 2)}}, options);
        ADD_FAILURE() << "expected InputError";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("row 'r'"), std::string::npos) << e.what();
    }
    MapPatch broken = Constant(1.0f, 2, 2);
    broken.values.pop_back();
    EXPECT_THROW(WriteMosaic(path, {{broken, Constant(1.0f, 2, 2)}}, options), InputError);
    options.row_captions = {"r", "extra"};
    EXPECT_THROW(WriteMosaic(path, {{Constant(1.0f, 2, 2), Constant(1.0f, 2, 2)}}, options),
                 InputError);
    options.row_captions = {"r"};
    options.panel_width_px = 4;
    EXPECT_THROW(WriteMosaic(path, {{Constant(1.0f, 2, 2), Constant(1.0f, 2, 2)}}, options),
                 ConfigError);
    options.panel_width_px = 240;
    options.value_min = 5.0;
    options.value_max = 1.0;
    EXPECT_THROW(WriteMosaic(path, {{Constant(1.0f, 2, 2), Constant(1.0f, 2, 2)}}, options),
                 ConfigError);
    EXPECT_EQ(dir.EntryCount(), 0u);
}

}  // namespace
}  // namespace pipewall
