#include "pipewall/plot/mosaic.h"

#include <algorithm>
#include <cmath>

#include "map/detail/axis_ticks.h"
#include "map/detail/colormap.h"
#include "map/detail/format.h"
#include "map/detail/png_writer.h"
#include "map/detail/raster.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

using detail::Canvas;
using detail::Rgb;

constexpr Rgb kPanelBorder{200, 200, 200};
constexpr int kGap = 8;
constexpr int kBarWidth = 24;

void DrawPanel(Canvas& canvas, int x0, int y0, const MapPatch& patch, const MosaicOptions& o,
               double lo, double hi) {
    const int w = o.panel_width_px;
    const int h = o.panel_height_px;
    canvas.FillRect(x0 - 1, y0 - 1, x0 + w + 1, y0 + h + 1, kPanelBorder);
    canvas.FillRect(x0, y0, x0 + w, y0 + h, detail::kWhite);
    if (patch.empty()) {
        for (int k = 0; k < std::min(w, h); ++k) {
            const int x = x0 + k * w / std::min(w, h);
            canvas.Set(x, y0 + k * h / std::min(w, h), kPanelBorder);
            canvas.Set(x, y0 + h - 1 - k * h / std::min(w, h), kPanelBorder);
        }
        return;
    }
    for (int py = 0; py < h; ++py) {
        const int r = std::min(patch.rows - 1, static_cast<int>((py + 0.5) * patch.rows / h));
        for (int px = 0; px < w; ++px) {
            const int c = std::min(patch.cols - 1, static_cast<int>((px + 0.5) * patch.cols / w));
            const float v = patch.values[static_cast<std::size_t>(r) * patch.cols + c];
            Rgb colour = detail::kNoDataGrey;
            if (std::isfinite(v)) {
                const double t = (v - lo) / (hi - lo);
                colour = o.diverging ? detail::Diverging(t) : detail::Viridis(t);
            }
            canvas.Set(x0 + px, y0 + py, colour);
        }
    }
}

}  // namespace

MapPatch CropMap(const MapGrid& grid, const std::vector<float>& values, double x_min, double x_max,
                 double theta_min, double theta_max) {
    ValidateGrid(grid, "crop");
    if (values.size() != grid.size()) {
        throw InputError("crop: layer has " + std::to_string(values.size()) +
                         " values but the grid " + std::to_string(grid.size()) + " pixels");
    }
    if (!std::isfinite(x_min) || !std::isfinite(x_max) || !(x_min < x_max)) {
        throw ConfigError("crop: x window must be finite with x_min < x_max, got [" +
                          detail::FormatNumber(x_min) + ", " + detail::FormatNumber(x_max) +
                          "] mm");
    }
    const double kTurn = 2.0 * M_PI;
    if (!(theta_min >= 0.0) || !(theta_max <= kTurn * (1.0 + 1e-12)) || !(theta_min < theta_max)) {
        throw ConfigError(
            "crop: theta window must satisfy 0 <= theta_min < theta_max <= 360 deg, "
            "got [" +
            detail::FormatNumber(theta_min * 180.0 / M_PI) + ", " +
            detail::FormatNumber(theta_max * 180.0 / M_PI) + "] deg");
    }
    const int i0 =
        std::max(0, static_cast<int>(std::ceil((x_min - grid.x_start) / grid.dx - 1e-9)));
    const int i1 = std::min(grid.n_x - 1,
                            static_cast<int>(std::floor((x_max - grid.x_start) / grid.dx + 1e-9)));
    const double dtheta = grid.dtheta();
    const int j0 = std::max(0, static_cast<int>(std::ceil(theta_min / dtheta - 1e-9)));
    const int j1 =
        std::min(grid.n_theta - 1, static_cast<int>(std::floor(theta_max / dtheta + 1e-9)));
    if (i0 > i1 || j0 > j1) {
        throw InputError("crop: no map pixel lies in the window x [" + detail::FormatNumber(x_min) +
                         ", " + detail::FormatNumber(x_max) + "] mm, theta [" +
                         detail::FormatNumber(theta_min * 180.0 / M_PI) + ", " +
                         detail::FormatNumber(theta_max * 180.0 / M_PI) + "] deg");
    }
    MapPatch patch;
    patch.x_start = grid.X(i0);
    patch.dx = grid.dx;
    patch.theta_start = grid.Theta(j0);
    patch.dtheta = dtheta;
    patch.rows = i1 - i0 + 1;
    patch.cols = j1 - j0 + 1;
    patch.values.reserve(static_cast<std::size_t>(patch.rows) * patch.cols);
    for (int i = i0; i <= i1; ++i) {
        for (int j = j0; j <= j1; ++j) patch.values.push_back(values[grid.Index(i, j)]);
    }
    return patch;
}

void MosaicOptions::Validate() const {
    if (panel_width_px < 16 || panel_height_px < 16) {
        throw ConfigError("mosaic: panels must be at least 16 x 16 px, got " +
                          std::to_string(panel_width_px) + " x " + std::to_string(panel_height_px));
    }
    if (!std::isnan(value_min) && !std::isnan(value_max) && !(value_min <= value_max)) {
        throw ConfigError("mosaic: value_min must not exceed value_max, got [" +
                          detail::FormatNumber(value_min) + ", " + detail::FormatNumber(value_max) +
                          "]");
    }
}

MosaicFrame WriteMosaicPng(const std::string& path,
                           const std::vector<std::vector<MapPatch>>& panels,
                           const MosaicOptions& options) {
    options.Validate();
    const int n_rows = static_cast<int>(panels.size());
    const int n_cols = static_cast<int>(options.column_captions.size());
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
    detail::ValueRange data;
    for (const auto& row : panels) {
        for (const MapPatch& patch : row) data.Extend(patch.values);
    }
    const detail::ValueRange range = detail::ResolveColourRange(
        data, options.diverging, options.value_min, options.value_max, "mosaic");
    const double lo = range.lo;
    const double hi = range.hi;

    const int text_h = detail::TextHeight(detail::kTextScale);
    int caption_w = 0;
    for (const std::string& c : options.row_captions) {
        caption_w = std::max(caption_w, detail::TextWidth(c, detail::kTextScale));
    }
    double step = 0.0;
    const std::vector<double> ticks = detail::LinearTicks(lo, hi, 5, step);
    std::vector<std::string> tick_labels;
    int tick_w = 0;
    for (const double t : ticks) {
        tick_labels.push_back(detail::FormatLinearTick(t, step));
        tick_w = std::max(tick_w, detail::TextWidth(tick_labels.back(), detail::kTextScale));
    }
    const std::string no_data = "no data";

    const int grid_x = detail::kMargin + caption_w + (caption_w > 0 ? 12 : 0);
    const int grid_y = detail::kMargin + (options.title.empty() ? 0 : text_h + 12) + text_h + 8;
    const int grid_w = n_cols * options.panel_width_px + (n_cols - 1) * kGap;
    const int grid_h = n_rows * options.panel_height_px + (n_rows - 1) * kGap;
    const int bar_x = grid_x + grid_w + 24;
    const int bar_y = grid_y + text_h + 8;
    const int bar_h = std::max(120, grid_h - 2 * (text_h + 8));
    const int panel_w = std::max({kBarWidth + detail::kTickGap + tick_w,
                                  detail::TextWidth(options.label, detail::kTextScale),
                                  text_h + 6 + detail::TextWidth(no_data, detail::kTextScale)});
    const int width =
        std::max(bar_x + panel_w + detail::kMargin,
                 detail::kMargin + detail::TextWidth(options.footnote, detail::kTextScale) +
                     detail::kMargin);
    const int content_bottom = std::max(grid_y + grid_h, bar_y + bar_h + 2 * text_h + 8);
    const int height =
        content_bottom + (options.footnote.empty() ? 0 : 10 + text_h) + detail::kMargin;

    Canvas canvas(width, height, detail::kWhite);
    if (!options.title.empty()) {
        detail::DrawText(canvas, detail::kMargin, detail::kMargin, options.title,
                         detail::kTextScale, detail::kInk);
    }
    for (int c = 0; c < n_cols; ++c) {
        const int x = grid_x + c * (options.panel_width_px + kGap);
        const int w = detail::TextWidth(options.column_captions[c], detail::kTextScale);
        detail::DrawText(canvas, x + (options.panel_width_px - w) / 2, grid_y - text_h - 6,
                         options.column_captions[c], detail::kTextScale, detail::kInk);
    }
    for (int r = 0; r < n_rows; ++r) {
        const int y = grid_y + r * (options.panel_height_px + kGap);
        detail::DrawText(canvas, detail::kMargin, y + (options.panel_height_px - text_h) / 2,
                         options.row_captions[r], detail::kTextScale, detail::kInk);
        for (int c = 0; c < n_cols; ++c) {
            DrawPanel(canvas, grid_x + c * (options.panel_width_px + kGap), y, panels[r][c],
                      options, lo, hi);
        }
    }

    detail::DrawText(canvas, bar_x, grid_y, options.label, detail::kTextScale, detail::kInk);
    for (int y = 0; y < bar_h; ++y) {
        const double t = 1.0 - static_cast<double>(y) / (bar_h - 1);
        canvas.FillRect(bar_x, bar_y + y, bar_x + kBarWidth, bar_y + y + 1,
                        options.diverging ? detail::Diverging(t) : detail::Viridis(t));
    }
    for (std::size_t k = 0; k < ticks.size(); ++k) {
        const int y =
            bar_y + static_cast<int>(std::lround((hi - ticks[k]) / (hi - lo) * (bar_h - 1)));
        canvas.FillRect(bar_x + kBarWidth, y, bar_x + kBarWidth + 4, y + 1, detail::kInk);
        detail::DrawText(canvas, bar_x + kBarWidth + detail::kTickGap, y - text_h / 2,
                         tick_labels[k], detail::kTextScale, detail::kInk);
    }
    const int legend_y = bar_y + bar_h + text_h;
    canvas.FillRect(bar_x, legend_y, bar_x + text_h, legend_y + text_h, detail::kNoDataGrey);
    detail::DrawText(canvas, bar_x + text_h + 6, legend_y, no_data, detail::kTextScale,
                     detail::kInk);
    if (!options.footnote.empty()) {
        detail::DrawText(canvas, detail::kMargin, content_bottom + 10, options.footnote,
                         detail::kTextScale, detail::kInk);
    }
    detail::WriteCanvasPng(path, canvas);
    MosaicFrame frame;
    frame.left = grid_x;
    frame.top = grid_y;
    frame.pitch_x = options.panel_width_px + kGap;
    frame.pitch_y = options.panel_height_px + kGap;
    return frame;
}

}  // namespace pipewall
