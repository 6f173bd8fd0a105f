#include "pipewall/report/html_report.h"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pipewall/error.h"
#include "pipewall/io/atomic_file.h"
#include "pipewall/map/map_image_io.h"
#include "pipewall/plot/line_plot.h"
#include "pipewall/plot/map_figure.h"
#include "pipewall/version.h"

namespace pipewall {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

constexpr int kHistogramBins = 60;
constexpr std::size_t kMaxPitRows = 500;

std::string Escape(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    for (const char c : text) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            case '\'': out += "&#39;"; break;
            default: out += c;
        }
    }
    return out;
}

std::string Base64(const std::string& bytes) {
    static constexpr char kAlphabet[] =
        "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((bytes.size() + 2) / 3 * 4);
    for (std::size_t k = 0; k < bytes.size(); k += 3) {
        const std::size_t n = std::min<std::size_t>(3, bytes.size() - k);
        std::uint32_t v = 0;
        for (std::size_t b = 0; b < 3; ++b) {
            v = (v << 8) | (b < n ? static_cast<unsigned char>(bytes[k + b]) : 0u);
        }
        for (std::size_t c = 0; c < 4; ++c) {
            out += c <= n ? kAlphabet[(v >> (18 - 6 * c)) & 0x3f] : '=';
        }
    }
    return out;
}

std::string Number(double value, int decimals) {
    if (!std::isfinite(value)) return "–";
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
    return buffer;
}

json ParseJson(const std::string& text, const char* what) {
    if (text.empty()) return nullptr;
    try {
        return json::parse(text);
    } catch (const json::exception& e) {
        throw InputError(std::string("report: ") + what + " is not JSON: " + e.what());
    }
}

// A private directory for the figures; the report embeds them and removes it.
class ScratchDir {
   public:
    ScratchDir() {
        static std::atomic<int> counter{0};
        path_ = fs::temp_directory_path() /
                ("pipewall_report_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
        std::error_code error;
        fs::create_directories(path_, error);
        if (error) throw IoError(path_.string() + ": cannot create: " + error.message());
    }
    ScratchDir(const ScratchDir&) = delete;
    ScratchDir& operator=(const ScratchDir&) = delete;
    ~ScratchDir() {
        std::error_code ignored;
        fs::remove_all(path_, ignored);
    }
    std::string File(const std::string& name) const { return (path_ / name).string(); }

   private:
    fs::path path_;
};

std::string PngDataUri(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    if (!in.good() && !in.eof()) throw IoError(path + ": cannot read the figure back");
    return "data:image/png;base64," + Base64(bytes);
}

std::string Figure(const std::string& uri, const std::string& alt, const std::string& caption) {
    return "<figure><img src=\"" + uri + "\" alt=\"" + Escape(alt) + "\"><figcaption>" +
           Escape(caption) + "</figcaption></figure>\n";
}

// Pixel counts of `values` in kHistogramBins bins over [lo, hi], as a step line.
PlotSeries HistogramSeries(const std::string& name, const std::vector<float>& values, double lo,
                           double hi) {
    std::vector<double> counts(kHistogramBins, 0.0);
    const double width = (hi - lo) / kHistogramBins;
    for (const float v : values) {
        if (!std::isfinite(v)) continue;
        const int bin = std::clamp(static_cast<int>((v - lo) / width), 0, kHistogramBins - 1);
        counts[bin] += 1.0;
    }
    PlotSeries s;
    s.name = name;
    s.markers = false;
    for (int b = 0; b < kHistogramBins; ++b) {
        s.x.push_back(lo + b * width);
        s.y.push_back(counts[b]);
        s.x.push_back(lo + (b + 1) * width);
        s.y.push_back(counts[b]);
    }
    return s;
}

PlotSeries Reference(const std::string& name, std::vector<double> x, std::vector<double> y) {
    PlotSeries s{name, std::move(x), std::move(y), LineStyle::kDashed, false};
    return s;
}

// A table row of cells that are already HTML.
std::string Row(const std::vector<std::string>& cells, const char* tag = "td") {
    std::string row = "<tr>";
    for (const std::string& c : cells) {
        row += std::string("<") + tag + ">" + c + "</" + tag + ">";
    }
    return row + "</tr>\n";
}

constexpr const char* kStyle = R"(
body { font-family: "DejaVu Sans", sans-serif; margin: 2em auto; max-width: 1400px; color: #141414; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.2em; border-bottom: 1px solid #ccc; margin-top: 1.8em; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #555; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f0f0f0; }
td.key { text-align: left; }
pre { background: #f7f7f7; border: 1px solid #ddd; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
.meta { color: #555; }
)";

// A row of a key and its value, both plain text.
std::string KeyRow(const std::string& key, const std::string& value) {
    return "<tr><td class=\"key\">" + Escape(key) + "</td><td>" + Escape(value) + "</td></tr>\n";
}

void CheckMapMatchesGrid(const ThicknessMap& map) {
    try {
        ValidateGrid(map.grid, "report");
    } catch (const ConfigError& e) {
        throw InputError(e.what());
    }
    const std::size_t n = map.grid.size();
    if (map.thickness.size() != n || (!map.normal_thickness.empty() &&
                                      map.normal_thickness.size() != n)) {
        throw InputError("report: the thickness and normal-thickness layers need n_x * n_theta = " +
                         std::to_string(n) + " values, got " +
                         std::to_string(map.thickness.size()) + " and " +
                         std::to_string(map.normal_thickness.size()));
    }
}

std::string PageHead(const ThicknessMap& map, const std::string& title) {
    std::ostringstream html;
    html << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
         << "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; "
            "img-src data:; style-src 'unsafe-inline'\">\n"
         << "<title>" << Escape(title) << "</title>\n<style>" << kStyle
         << "</style>\n</head>\n<body>\n<h1>" << Escape(title) << "</h1>\n"
         << "<p class=\"meta\">pipewall " << Escape(kVersion) << " · grid " << map.grid.n_x
         << " × " << map.grid.n_theta << " pixels, x " << Number(map.grid.X(0), 2) << " – "
         << Number(map.grid.X(map.grid.n_x - 1), 2) << " mm every " << Number(map.grid.dx, 3)
         << " mm, θ every " << Number(360.0 / map.grid.n_theta, 3) << "°</p>\n";
    return html.str();
}

// The normal thickness is drawn on the radial map's scale, so that colours compare.
std::string MapSections(const ThicknessMap& map, const ScratchDir& scratch) {
    std::string html = "<h2>Thickness map</h2>\n";
    MapFigureOptions map_options;
    map_options.label = "radial thickness [mm]";
    const MapFigureFrame frame = WriteMapFigure(scratch.File("thickness.png"),
                                                MapPatchOf(map.grid, map.thickness), map.filled,
                                                map_options);
    html += Figure(PngDataUri(scratch.File("thickness.png")), "thickness map",
                   "Radial wall thickness (outer − inner radius along each ray). Grey: no data; "
                   "hatched: hole-filled.");
    if (!map.normal_thickness.empty()) {
        html += "<h2>Normal thickness map</h2>\n";
        MapFigureOptions normal_options;
        normal_options.label = "normal thickness [mm]";
        normal_options.value_min = frame.value_min;
        normal_options.value_max = frame.value_max;
        WriteMapFigure(scratch.File("normal.png"), MapPatchOf(map.grid, map.normal_thickness),
                       map.filled, normal_options);
        html += Figure(PngDataUri(scratch.File("normal.png")), "normal thickness map",
                       "Normal (minimum) thickness: distance from the inner wall to the nearest "
                       "point of the outer wall, on the radial map's colour scale.");
    }
    return html;
}

// Needs a finite thickness: the range starts from the map's min and max.
std::string HistogramSection(const ThicknessMap& map, const MapStats& stats,
                             const std::optional<MetalLossReport>& metal_loss,
                             const ScratchDir& scratch) {
    std::string html = "<h2>Thickness histogram</h2>\n";
    double lo = stats.min;
    double hi = stats.max;
    for (const float v : map.normal_thickness) {
        if (!std::isfinite(v)) continue;
        lo = std::min(lo, static_cast<double>(v));
        hi = std::max(hi, static_cast<double>(v));
    }
    if (lo == hi) {
        lo -= 0.5;
        hi += 0.5;
    }
    std::vector<PlotSeries> series{HistogramSeries("radial", map.thickness, lo, hi)};
    if (!map.normal_thickness.empty()) {
        series.push_back(HistogramSeries("normal", map.normal_thickness, lo, hi));
    }
    if (metal_loss) {
        double top = 0.0;
        for (const PlotSeries& s : series) {
            top = std::max(top, *std::max_element(s.y.begin(), s.y.end()));
        }
        const double nominal = metal_loss->nominal;
        series.push_back(Reference("nominal", {nominal, nominal}, {0.0, top}));
    }
    LinePlotOptions options;
    options.x_label = "thickness [mm]";
    options.y_label = "pixels";
    options.width_px = 1000;
    options.height_px = 420;
    WriteLinePlot(scratch.File("histogram.png"), series, options);
    html += Figure(PngDataUri(scratch.File("histogram.png")), "thickness histogram",
                   "Pixels per thickness bin (" + std::to_string(kHistogramBins) + " bins of " +
                       Number((hi - lo) / kHistogramBins, 3) + " mm).");
    return html;
}

// The heading always; the plot only when some row has a thickness.
std::string RiverBottomSection(const MapGrid& grid, const MetalLossReport& loss,
                               const ScratchDir& scratch) {
    std::string html = "<h2>River bottom</h2>\n";
    PlotSeries bottom{"thinnest wall", {}, {}, LineStyle::kSolid, false};
    for (const RiverBottomPoint& p : loss.river_bottom) {
        bottom.x.push_back(p.x);
        bottom.y.push_back(p.min_thickness);
    }
    const double x0 = grid.X(0);
    const double x1 = grid.X(grid.n_x - 1);
    std::vector<PlotSeries> series{bottom,
                                   Reference("nominal", {x0, x1}, {loss.nominal, loss.nominal}),
                                   Reference("pit threshold", {x0, x1},
                                             {loss.nominal - loss.threshold,
                                              loss.nominal - loss.threshold})};
    LinePlotOptions options;
    options.x_label = "x [mm]";
    options.y_label = "thinnest wall in the row [mm]";
    options.y_include_zero = false;
    options.width_px = 1000;
    options.height_px = 420;
    const bool any = std::any_of(bottom.y.begin(), bottom.y.end(),
                                 [](double v) { return std::isfinite(v); });
    if (any) {
        WriteLinePlot(scratch.File("river_bottom.png"), series, options);
        html += Figure(PngDataUri(scratch.File("river_bottom.png")), "river-bottom plot",
                       "Minimum thickness of each map row (the river-bottom path of "
                       "B31G/RSTRENG assessments) against the nominal wall of " +
                           Number(loss.nominal, 3) + " mm (" +
                           (loss.nominal_estimated ? "estimated: robust mode of the map"
                                                   : "given") +
                           ").");
    }
    return html;
}

std::string PitsSection(const MetalLossReport& loss) {
    std::ostringstream html;
    html << "<h2>Pits</h2>\n<p>" << loss.pits.size() << " pit"
         << (loss.pits.size() == 1 ? "" : "s") << " losing more than "
         << Number(loss.threshold, 3) << " mm, deepest first.</p>\n";
    if (loss.pits.empty()) return html.str();
    html << "<table>\n"
         << Row({"id", "x [mm]", "θ [°]", "max depth [mm]", "min remaining [mm]", "area [mm²]",
                 "volume [mm³]", "axial extent [mm]", "circumferential extent [mm]", "pixels",
                 "wall"},
                "th");
    for (std::size_t k = 0; k < loss.pits.size() && k < kMaxPitRows; ++k) {
        const Pit& p = loss.pits[k];
        html << Row({std::to_string(p.id), Number(p.x, 2), Number(p.theta_deg, 2),
                     Number(p.max_depth, 3), Number(p.min_remaining, 3), Number(p.area, 2),
                     Number(p.volume, 2), Number(p.axial_extent, 2),
                     Number(p.circumferential_extent, 2), std::to_string(p.pixels),
                     Escape(LossSideName(p.side))});
    }
    html << "</table>\n";
    if (loss.pits.size() > kMaxPitRows) {
        html << "<p>The first " << kMaxPitRows << " of " << loss.pits.size()
             << " pits; all of them are in the run's pit table.</p>\n";
    }
    return html.str();
}

// The map's figures, the metal loss's headline figures, and the summary's plain values.
std::string StatisticsSection(const MapStats& stats,
                              const std::optional<MetalLossReport>& metal_loss,
                              const json& summary) {
    std::string html = "<h2>Statistics</h2>\n<table>\n";
    html += KeyRow("pixels", std::to_string(stats.pixels));
    html += KeyRow("with a thickness",
                   std::to_string(stats.finite) + " (" + Number(100.0 * stats.coverage, 2) + " %)");
    html += KeyRow("thickness min / mean / max [mm]", Number(stats.min, 3) + " / " +
                                                          Number(stats.mean, 3) + " / " +
                                                          Number(stats.max, 3));
    html += KeyRow("no-data regions", std::to_string(stats.hole_count));
    if (metal_loss) {
        html += KeyRow("nominal wall [mm]",
                       Number(metal_loss->nominal, 3) +
                           (metal_loss->nominal_estimated ? " (estimated)" : ""));
        if (!metal_loss->pits.empty()) {
            html += KeyRow("deepest pit [mm]", Number(metal_loss->pits.front().max_depth, 3));
            html += KeyRow("thinnest remaining wall [mm]",
                           Number(metal_loss->pits.front().min_remaining, 3));
        }
    }
    if (summary.is_object()) {
        for (const auto& [key, value] : summary.items()) {
            if (value.is_primitive() && !value.is_null()) {
                html += KeyRow(key, value.is_string() ? value.get<std::string>() : value.dump());
            }
        }
    }
    return html + "</table>\n";
}

// Empty when the summary has no warnings.
std::string WarningsSection(const json& summary) {
    if (!(summary.is_object() && summary.contains("warnings") && summary["warnings"].is_array() &&
          !summary["warnings"].empty())) {
        return "";
    }
    std::string html = "<h3>Warnings</h3>\n<ul>\n";
    for (const json& w : summary["warnings"]) {
        html += "<li>" + Escape(w.is_string() ? w.get<std::string>() : w.dump()) + "</li>\n";
    }
    return html + "</ul>\n";
}

std::string ProvenanceSection(const std::optional<PixelProvenance>& provenance) {
    std::string html = "<h2>Provenance</h2>\n";
    if (!provenance) return html + "<p>Not recorded for this map.</p>\n";
    const PixelProvenance& p = *provenance;
    const double total =
        static_cast<double>(p.measured + p.hole_filled + p.no_data + p.outside_coverage);
    const auto share = [&](std::size_t count) {
        return std::to_string(count) + " (" +
               Number(total > 0 ? 100.0 * count / total : 0.0, 2) + " %)";
    };
    html += "<table>\n";
    html += KeyRow("measured", share(p.measured));
    html += KeyRow("hole-filled", share(p.hole_filled));
    html += KeyRow("no data", share(p.no_data));
    html += KeyRow("outside coverage", share(p.outside_coverage));
    html += "</table>\n";
    if (!p.note.empty()) html += "<p>" + Escape(p.note) + "</p>\n";
    return html;
}

// The config in full, and the whole run summary folded away.
std::string ConfigurationSection(const json& config, const json& summary) {
    std::string html = "<h2>Configuration</h2>\n";
    if (!config.is_null()) {
        html += "<pre>" + Escape(config.dump(2)) + "</pre>\n";
    } else {
        html += "<p>Not given.</p>\n";
    }
    if (summary.is_object()) {
        html += "<details><summary>Run summary (JSON)</summary><pre>" + Escape(summary.dump(2)) +
                "</pre></details>\n";
    }
    return html;
}

}  // namespace

PixelProvenance CountPixelProvenance(const ThicknessMap& map) {
    PixelProvenance p;
    if (!map.provenance.empty()) {
        for (const std::uint8_t code : map.provenance) {
            switch (static_cast<PixelSource>(code)) {
                case PixelSource::kMeasured: ++p.measured; break;
                case PixelSource::kHoleFilled: ++p.hole_filled; break;
                case PixelSource::kOutsideCoverage: ++p.outside_coverage; break;
                case PixelSource::kNoData: ++p.no_data; break;
            }
        }
        return p;
    }
    for (std::size_t k = 0; k < map.thickness.size(); ++k) {
        if (!std::isfinite(map.thickness[k])) {
            ++p.no_data;
        } else if (!map.filled.empty() && map.filled[k]) {
            ++p.hole_filled;
        } else {
            ++p.measured;
        }
    }
    p.note = "This map has no provenance layer: pixels outside the coverage count as no data.";
    return p;
}

ReportFigures RenderReportFigures(const ThicknessMap& map,
                                  const std::optional<MetalLossReport>& metal_loss) {
    CheckMapMatchesGrid(map);
    const MapStats stats = ComputeMapStats(map);
    ScratchDir scratch;
    ReportFigures figures;
    figures.maps = MapSections(map, scratch);
    if (stats.finite > 0) figures.histogram = HistogramSection(map, stats, metal_loss, scratch);
    if (metal_loss) figures.river_bottom = RiverBottomSection(map.grid, *metal_loss, scratch);
    return figures;
}

std::string RenderHtmlReport(const ThicknessMap& map, const ReportInputs& inputs,
                             const ReportFigures& figures) {
    CheckMapMatchesGrid(map);
    const json summary = ParseJson(inputs.summary_json, "summary_json");
    const json config = ParseJson(inputs.config_json, "config_json");
    const MapStats stats = ComputeMapStats(map);

    std::string html = PageHead(map, inputs.title);
    html += figures.maps;
    html += figures.histogram;
    if (inputs.metal_loss) {
        html += figures.river_bottom;
        html += PitsSection(*inputs.metal_loss);
    }
    html += StatisticsSection(stats, inputs.metal_loss, summary);
    html += WarningsSection(summary);
    html += ProvenanceSection(inputs.provenance);
    html += ConfigurationSection(config, summary);
    html += "<p class=\"meta\">Written by pipewall " + Escape(kVersion) + ".</p>\n";
    html += "</body>\n</html>\n";
    return html;
}

std::string RenderHtmlReport(const ThicknessMap& map, const ReportInputs& inputs) {
    // Bad input fails before any figure is drawn.
    CheckMapMatchesGrid(map);
    ParseJson(inputs.summary_json, "summary_json");
    ParseJson(inputs.config_json, "config_json");
    return RenderHtmlReport(map, inputs, RenderReportFigures(map, inputs.metal_loss));
}

void WriteHtmlReport(const std::string& path, const ThicknessMap& map,
                     const ReportInputs& inputs) {
    WriteTextFileAtomically(path, RenderHtmlReport(map, inputs));
}

}  // namespace pipewall
