#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "pipewall/map/metal_loss.h"
#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// Where a map's pixels came from, counted over the grid (PixelSource of the provenance layer).
struct PixelProvenance {
    std::size_t measured = 0;
    std::size_t hole_filled = 0;
    std::size_t no_data = 0;
    std::size_t outside_coverage = 0;
    /// One line shown under the counts, e.g. which count a source could not tell apart; may be
    /// empty.
    std::string note;
};

/// The map's pixels counted by their PixelSource. Without a provenance layer (a map from an
/// older run, or another tool), finite pixels are measured or, where `filled`, hole-filled, and
/// the rest no data; `note` then says that outside-coverage pixels count as no data.
PixelProvenance CountPixelProvenance(const ThicknessMap& map);

/// What a report shows besides the thickness map itself.
struct ReportInputs {
    /// Heading and page title, e.g. the scan's name.
    std::string title = "pipewall report";
    /// Pits, river-bottom profile and nominal wall (AnalyseMetalLoss); nullopt = not analysed.
    std::optional<MetalLossReport> metal_loss;
    std::optional<PixelProvenance> provenance;
    /// The run summary and the fully defaulted config as JSON text (e.g. `json.dump()`); the
    /// config is shown in full, pretty-printed; from the summary the report shows the input file,
    /// total seconds and warnings where present. Empty = none.
    std::string summary_json;
    std::string config_json;
};

/// One self-contained HTML page for a scan: every figure embedded as a base64 PNG data URI,
/// inline CSS, no script and nothing fetched from anywhere (a Content-Security-Policy says so to
/// the browser). Sections: the thickness map (x in mm, θ in degrees, colour bar; hole-filled
/// pixels hatched), the map's normal_thickness layer when it has one (on the thickness map's
/// colour scale),
/// a histogram of the thickness, the river-bottom plot (thinnest wall against x, with the
/// nominal wall) and the pit table when `metal_loss` is given, the map statistics, the
/// provenance counts, the config and the pipewall version. All text is HTML-escaped. Figures
/// are drawn with the plot module into a private temporary directory, removed afterwards.
/// Throws InputError when the map's thickness (or normal_thickness) does not match its grid or
/// summary_json / config_json is not JSON, IoError when the figures cannot be written.
std::string RenderHtmlReport(const ThicknessMap& map, const ReportInputs& inputs);

/// The report's figures as HTML sections with their PNGs embedded: drawn apart from the rest of
/// the page, so that a caller (`pipewall run`) can draw them while it writes its other outputs,
/// before the summary the page shows is complete. RenderHtmlReport(map, inputs) is
/// RenderHtmlReport(map, inputs, RenderReportFigures(map, inputs.metal_loss)).
struct ReportFigures {
    std::string maps;          ///< the thickness map, and the normal thickness when the map has it
    std::string histogram;     ///< empty when the map has no finite thickness
    std::string river_bottom;  ///< empty when `metal_loss` was not given
};

/// Draws the figures of a report of `map` (see RenderHtmlReport). Throws as RenderHtmlReport.
ReportFigures RenderReportFigures(const ThicknessMap& map,
                                  const std::optional<MetalLossReport>& metal_loss);

/// The page of RenderHtmlReport with figures drawn earlier by RenderReportFigures of the same map
/// and metal loss.
std::string RenderHtmlReport(const ThicknessMap& map, const ReportInputs& inputs,
                             const ReportFigures& figures);

/// RenderHtmlReport written to `path` atomically. Throws as RenderHtmlReport, and IoError naming
/// `path` when it cannot be written.
void WriteHtmlReport(const std::string& path, const ThicknessMap& map, const ReportInputs& inputs);

}  // namespace pipewall
