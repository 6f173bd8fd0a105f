#include "pipewall/plot/mosaic.h"

#include <plplot.h>

#include <algorithm>
#include <cmath>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "plot/detail/colour_range.h"
#include "plot/detail/map_drawing.h"
#include "plot/detail/plot_stream.h"

namespace pipewall {
namespace {

using detail::PlotStream;

constexpr PlotColour kInk{20, 20, 20};
constexpr PlotColour kPanelBorder{200, 200, 200};
constexpr int kGap = 8;
constexpr int kBarWidth = 24;
constexpr int kMargin = 16;
// Text metrics at the stream's character scale, px (see line_plot.cpp).
constexpr double kTextHeight = 14.0;
constexpr double kCharWidth = 7.5;

// One panel in pixels [x0, x0 + w] × [y0, y0 + h]: θ across, x down.
void DrawPanel(const PlotStream& stream, double x0, double y0, const MapPatch& patch,
               const MosaicOptions& o, double lo, double hi) {
    const double w = o.panel_width_px;
    const double h = o.panel_height_px;
    // World: columns across, rows counted from the bottom, so that row 0 is at the top.
    stream.SetPixelViewport(x0, y0, x0 + w, y0 + h, 0.0, 1.0, 0.0, 1.0);
    if (patch.empty()) {
        stream.SetColour(kPanelBorder);
        PLFLT x[] = {0.0, 1.0};
        PLFLT y[] = {0.0, 1.0};
        PLFLT y_down[] = {1.0, 0.0};
        plline(2, x, y);
        plline(2, x, y_down);
    } else {
        std::vector<double> across(patch.values.size());
        for (int i = 0; i < patch.rows; ++i) {
            for (int j = 0; j < patch.cols; ++j) {
                across[static_cast<std::size_t>(j) * patch.rows + (patch.rows - 1 - i)] =
                    patch.values[static_cast<std::size_t>(i) * patch.cols + j];
            }
        }
        detail::DrawLayer(stream, patch.cols, patch.rows, across, 0.0, 1.0, 0.0, 1.0, lo, hi,
                          o.diverging);
    }
    // The border runs just outside the panel, which keeps all of its pixels.
    stream.SetPixelViewport(x0 - 1, y0 - 1, x0 + w + 1, y0 + h + 1, 0.0, 1.0, 0.0, 1.0);
    stream.SetColour(kPanelBorder);
    plbox("bc", 0.0, 0, "bc", 0.0, 0);
}

// Throws InputError when the panel rows do not match the captions or a patch's values do not
// match its size.
void CheckPanels(const std::string& path, const std::vector<std::vector<MapPatch>>& panels,
                 const MosaicOptions& options, int n_rows, int n_cols) {
    if (n_rows == 0 || n_cols == 0) {
        throw InputError("mosaic: " + path + ": needs at least one row and one column, got " +
                         std::to_string(n_rows) + " rows and " + std::to_string(n_cols) +
                         " column captions");
    }
    if (options.row_captions.size() != panels.size()) {
        throw InputError("mosaic: " + path + ": one row caption per row needed, got " +
                         std::to_string(options.row_captions.size()) + " for " +
                         std::to_string(n_rows) + " rows");
    }
    for (int r = 0; r < n_rows; ++r) {
        if (static_cast<int>(panels[r].size()) != n_cols) {
            throw InputError("mosaic: row '" + options.row_captions[r] + "' has " +
                             std::to_string(panels[r].size()) + " panels, expected " +
                             std::to_string(n_cols));
        }
        for (const MapPatch& patch : panels[r]) {
            if (patch.values.size() != static_cast<std::size_t>(patch.rows) * patch.cols ||
                patch.rows < 0 || patch.cols < 0) {
                throw InputError("mosaic: a patch of row '" + options.row_captions[r] + "' has " +
                                 std::to_string(patch.values.size()) + " values for " +
                                 std::to_string(patch.rows) + " x " + std::to_string(patch.cols) +
                                 " pixels");
            }
        }
    }
}

// One colour scale for every panel, so that panels compare by colour.
detail::ValueRange SharedColourRange(const std::vector<std::vector<MapPatch>>& panels,
                                     const MosaicOptions& options) {
    detail::ValueRange data;
    for (const auto& row : panels) {
        for (const MapPatch& patch : row) data.Extend(patch.values);
    }
    return detail::ResolveColourRange(data, options.diverging, options.value_min, options.value_max,
                                      "mosaic");
}

// Where the parts of a mosaic go, px (y grows downward): row captions, the grid of panels from
// (grid_x, grid_y), the colour bar and its swatches right of it, the footnote under everything.
struct MosaicLayout {
    double grid_x = 0.0;
    double grid_y = 0.0;
    double bar_x = 0.0;
    double bar_y = 0.0;
    double bar_h = 0.0;
    double content_bottom = 0.0;
    int width = 0;
    int height = 0;
};

MosaicLayout LayOutMosaic(const MosaicOptions& options, int n_rows, int n_cols) {
    MosaicLayout layout;
    std::size_t caption_chars = 0;
    for (const std::string& c : options.row_captions) {
        caption_chars = std::max(caption_chars, c.size());
    }
    const double caption_w = kCharWidth * caption_chars;
    layout.grid_x = std::round(kMargin + caption_w + (caption_w > 0 ? 12 : 0));
    layout.grid_y =
        std::round(kMargin + (options.title.empty() ? 0 : 2 * kTextHeight) + 1.5 * kTextHeight);
    const double grid_w = n_cols * options.panel_width_px + (n_cols - 1) * kGap;
    const double grid_h = n_rows * options.panel_height_px + (n_rows - 1) * kGap;
    layout.bar_x = layout.grid_x + grid_w + 24;
    layout.bar_y = layout.grid_y + kTextHeight;
    layout.bar_h = std::max(120.0, grid_h - 4 * kTextHeight);
    const double panel_w = kBarWidth + 60 + 3 * kTextHeight;
    layout.width = static_cast<int>(std::max(layout.bar_x + panel_w + kMargin,
                                             2.0 * kMargin + kCharWidth * options.footnote.size()));
    layout.content_bottom =
        std::max(layout.grid_y + grid_h, layout.bar_y + layout.bar_h + 3 * kTextHeight);
    layout.height = static_cast<int>(layout.content_bottom +
                                     (options.footnote.empty() ? 0 : 10 + kTextHeight) + kMargin);
    return layout;
}

// The title, the column and row captions and the footnote, on the page, whose world y is
// height - pixel y.
void DrawCaptions(const PlotStream& stream, const MosaicLayout& layout,
                  const MosaicOptions& options) {
    const int n_rows = static_cast<int>(options.row_captions.size());
    const int n_cols = static_cast<int>(options.column_captions.size());
    stream.SetPageViewport();
    stream.SetColour(kInk);
    const auto text = [&](double x, double y, double just, const std::string& s) {
        plptex(x, layout.height - y, 1.0, 0.0, just, s.c_str());
    };
    if (!options.title.empty()) text(kMargin, kMargin + 0.5 * kTextHeight, 0.0, options.title);
    for (int c = 0; c < n_cols; ++c) {
        text(layout.grid_x + c * (options.panel_width_px + kGap) + 0.5 * options.panel_width_px,
             layout.grid_y - 0.8 * kTextHeight, 0.5, options.column_captions[c]);
    }
    for (int r = 0; r < n_rows; ++r) {
        text(kMargin,
             layout.grid_y + r * (options.panel_height_px + kGap) + 0.5 * options.panel_height_px,
             0.0, options.row_captions[r]);
    }
    if (!options.footnote.empty()) {
        text(kMargin, layout.content_bottom + 10 + 0.5 * kTextHeight, 0.0, options.footnote);
    }
}

}  // namespace

void MosaicOptions::Validate() const {
    if (panel_width_px < 16 || panel_height_px < 16) {
        throw ConfigError("mosaic: panels must be at least 16 x 16 px, got " +
                          std::to_string(panel_width_px) + " x " + std::to_string(panel_height_px));
    }
    if (!std::isnan(value_min) && !std::isnan(value_max) && !(value_min <= value_max)) {
        throw ConfigError("mosaic: value_min must not exceed value_max, got [" +
                          detail::FormatPlotNumber(value_min) + ", " + detail::FormatPlotNumber(value_max) +
                          "]");
    }
}

MosaicFrame WriteMosaic(const std::string& path, const std::vector<std::vector<MapPatch>>& panels,
                        const MosaicOptions& options) {
    options.Validate();
    const int n_rows = static_cast<int>(panels.size());
    const int n_cols = static_cast<int>(options.column_captions.size());
    CheckPanels(path, panels, options, n_rows, n_cols);
    const detail::ValueRange range = SharedColourRange(panels, options);
    const MosaicLayout layout = LayOutMosaic(options, n_rows, n_cols);

    WriteFileAtomically(path, [&](const std::string& temporary) {
        PlotStream stream(temporary, options.format, layout.width, layout.height);
        detail::SetColourMap(options.diverging);
        for (int r = 0; r < n_rows; ++r) {
            for (int c = 0; c < n_cols; ++c) {
                DrawPanel(stream, layout.grid_x + c * (options.panel_width_px + kGap),
                          layout.grid_y + r * (options.panel_height_px + kGap), panels[r][c],
                          options, range.lo, range.hi);
            }
        }
        detail::DrawColourBar(stream, layout.bar_x, layout.bar_y, layout.bar_x + kBarWidth,
                              layout.bar_y + layout.bar_h, range.lo, range.hi, options.label);
        detail::DrawSwatches(stream, layout.bar_x, layout.bar_y + layout.bar_h + 2 * kTextHeight,
                             false, options.diverging);
        DrawCaptions(stream, layout, options);
        stream.Finish();
    });
    MosaicFrame frame;
    frame.left = static_cast<int>(layout.grid_x);
    frame.top = static_cast<int>(layout.grid_y);
    frame.pitch_x = options.panel_width_px + kGap;
    frame.pitch_y = options.panel_height_px + kGap;
    return frame;
}

}  // namespace pipewall
