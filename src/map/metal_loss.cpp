#include "pipewall/map/metal_loss.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <set>
#include <sstream>

#include "pipewall/map/map_regions.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr double kRadToDeg = 180.0 / M_PI;

// Of the finite values; NaN when there is none.
double Median(std::vector<double> v) {
    v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !std::isfinite(x); }), v.end());
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    const auto mid = v.begin() + std::ptrdiff_t(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

// The most common thickness: 0.01 mm bins smoothed over ±2 bins, then the median of the values
// within 0.05 mm of the peak (the shallow rims of pits pull a mean down).
double RobustMode(const std::vector<float>& thickness) {
    std::map<long, double> bins;
    for (float t : thickness) {
        if (std::isfinite(t)) bins[std::lround(double(t) / 0.01)] += 1.0;
    }
    long best = 0;
    double best_count = -1.0;
    for (const auto& [bin, count] : bins) {
        double smoothed = 0.0;
        for (long k = bin - 2; k <= bin + 2; ++k) {
            const auto it = bins.find(k);
            if (it != bins.end()) smoothed += it->second;
        }
        if (smoothed > best_count) {
            best_count = smoothed;
            best = bin;
        }
    }
    const double peak = best * 0.01;
    std::vector<double> near_peak;
    for (float t : thickness) {
        if (std::isfinite(t) && std::abs(t - peak) <= 0.05) near_peak.push_back(t);
    }
    return near_peak.empty() ? peak : Median(std::move(near_peak));
}

std::string Number(double v, int digits = 6) {
    if (!std::isfinite(v)) return "";
    char text[40];
    std::snprintf(text, sizeof text, "%.*g", digits, v);
    return text;
}

}  // namespace

const char* LossSideName(LossSide side) {
    switch (side) {
        case LossSide::kInner:
            return "inner";
        case LossSide::kBoth:
            return "both";
        case LossSide::kOuter:
            break;
    }
    return "outer";
}

void MetalLossParams::Validate() const {
    const auto fail = [](const std::string& key, const std::string& what, double got) {
        throw ConfigError("metal_loss." + key + ": " + what + ", got " + Number(got));
    };
    if (!std::isnan(nominal) && !(nominal > 0.0 && std::isfinite(nominal)))
        fail("nominal", "must be > 0 mm or null (estimated)", nominal);
    if (!(threshold > 0.0) || !std::isfinite(threshold)) fail("threshold", "must be > 0 mm", threshold);
    if (!(min_area >= 0.0) || !std::isfinite(min_area)) fail("min_area", "must be >= 0 mm²", min_area);
    if (!(block_length > 0.0) || !std::isfinite(block_length))
        fail("block_length", "must be > 0 mm", block_length);
    if (!(block_degrees >= 1.0 && block_degrees <= 360.0))
        fail("block_degrees", "must be in [1, 360]", block_degrees);
}

namespace {

// The layers AnalyseMetalLoss reads, each matching the grid, and at least one measured pixel.
void CheckLossMap(const ThicknessMap& map) {
    const MapGrid& g = map.grid;
    ValidateGrid(g, "metal_loss");
    if (map.thickness.size() != g.size()) {
        throw InputError("metal_loss: the map's thickness layer does not match its grid");
    }
    if (std::none_of(map.thickness.begin(), map.thickness.end(), [](float t) { return std::isfinite(t); })) {
        throw InputError("metal_loss: the map has no measured pixel");
    }
    if (map.inner_radius.size() != g.size() || map.outer_radius.size() != g.size()) {
        throw InputError("metal_loss: the map needs its inner_radius and outer_radius layers (areas "
                         "and volumes are measured on the wall's radius)");
    }
}

// The map read as metal lost from the nominal wall.
struct LossMap {
    const ThicknessMap& map;
    double nominal;

    // nominal − thickness at pixel k, mm.
    double Loss(std::size_t k) const { return nominal - double(map.thickness[k]); }
};

// Each column's typical radii: where a pit took metal, that wall's radius left them.
struct TypicalRadii {
    std::vector<double> inner, outer;  // per column
};

TypicalRadii ColumnTypicalRadii(const ThicknessMap& map) {
    const MapGrid& g = map.grid;
    TypicalRadii typical{std::vector<double>(g.n_theta, 0.0), std::vector<double>(g.n_theta, 0.0)};
    const double inner_overall = Median({map.inner_radius.begin(), map.inner_radius.end()});
    const double outer_overall = Median({map.outer_radius.begin(), map.outer_radius.end()});
    for (int j = 0; j < g.n_theta; ++j) {
        std::vector<double> in, out;
        for (int i = 0; i < g.n_x; ++i) {
            in.push_back(map.inner_radius[g.Index(i, j)]);
            out.push_back(map.outer_radius[g.Index(i, j)]);
        }
        // A column with no measured radius (all hole-filled) takes the whole map's.
        typical.inner[j] = Median(in);
        typical.outer[j] = Median(out);
        if (std::isnan(typical.inner[j])) typical.inner[j] = inner_overall;
        if (std::isnan(typical.outer[j])) typical.outer[j] = outer_overall;
    }
    return typical;
}

// The wall whose radius moved by at least 70 % of the region's total movement; outer when
// neither radius moved.
LossSide JudgeLossSide(const std::vector<std::size_t>& pixels, const ThicknessMap& map,
                       const TypicalRadii& typical) {
    const MapGrid& g = map.grid;
    double outer_drop = 0.0, inner_rise = 0.0;
    for (std::size_t k : pixels) {
        const int j = int(k % std::size_t(g.n_theta));
        if (std::isfinite(map.inner_radius[k]) && std::isfinite(map.outer_radius[k])) {
            outer_drop += typical.outer[j] - map.outer_radius[k];
            inner_rise += map.inner_radius[k] - typical.inner[j];
        }
    }
    const double total = std::max(outer_drop, 0.0) + std::max(inner_rise, 0.0);
    return total <= 0.0 || outer_drop >= 0.7 * total ? LossSide::kOuter
           : inner_rise >= 0.7 * total               ? LossSide::kInner
                                                     : LossSide::kBoth;
}

// Areas lie on the wall's undamaged surface (the column's typical radius); volumes are the
// annular sectors between that surface and the corroded one.
struct PixelRadii {
    double area = 0.0;
    double volume = 0.0;
};

PixelRadii RadiiOfLoss(LossSide side, double inner_typical, double outer_typical, double depth) {
    PixelRadii radii;
    switch (side) {
        case LossSide::kOuter:
            radii.area = outer_typical;
            radii.volume = radii.area - 0.5 * depth;
            break;
        case LossSide::kInner:
            radii.area = inner_typical;
            radii.volume = radii.area + 0.5 * depth;
            break;
        case LossSide::kBoth:
            radii.area = radii.volume = 0.5 * (inner_typical + outer_typical);
            break;
    }
    return radii;
}

// The pit of one loss region (its id not yet given); none when smaller than min_area.
std::optional<Pit> MeasurePit(const std::vector<std::size_t>& pixels, const LossMap& loss,
                              const TypicalRadii& typical, double min_area) {
    const MapGrid& g = loss.map.grid;
    const double dtheta = g.dtheta();
    Pit pit;
    pit.side = JudgeLossSide(pixels, loss.map, typical);
    std::set<int> rows, columns;
    std::size_t deepest = pixels.front();
    double mean_radius = 0.0;
    for (std::size_t k : pixels) {
        const int i = int(k / std::size_t(g.n_theta)), j = int(k % std::size_t(g.n_theta));
        rows.insert(i);
        columns.insert(j);
        const double depth = loss.Loss(k);
        const PixelRadii radii = RadiiOfLoss(pit.side, typical.inner[j], typical.outer[j], depth);
        pit.area += g.dx * dtheta * radii.area;
        pit.volume += depth * g.dx * dtheta * radii.volume;
        mean_radius += radii.area;
        if (depth > loss.Loss(deepest)) deepest = k;
    }
    mean_radius /= double(pixels.size());
    if (pit.area < min_area) return std::nullopt;
    pit.pixels = pixels.size();
    pit.x = g.X(int(deepest / std::size_t(g.n_theta)));
    pit.theta_deg = g.Theta(int(deepest % std::size_t(g.n_theta))) * kRadToDeg;
    pit.max_depth = loss.Loss(deepest);
    pit.min_remaining = loss.map.thickness[deepest];
    pit.axial_extent = double(*rows.rbegin() - *rows.begin() + 1) * g.dx;
    pit.circumferential_extent = double(columns.size()) * dtheta * mean_radius;
    return pit;
}

// The pits, deepest first and numbered so.
std::vector<Pit> FindPits(const LossMap& loss, const MetalLossParams& params) {
    const TypicalRadii typical = ColumnTypicalRadii(loss.map);
    const MapRegions regions = LabelRegions(loss.map.grid, [&](std::size_t k) {
        return std::isfinite(loss.map.thickness[k]) && loss.Loss(k) > params.threshold;
    });
    std::vector<Pit> pits;
    for (const std::vector<std::size_t>& pixels : regions.pixels) {
        if (const std::optional<Pit> pit = MeasurePit(pixels, loss, typical, params.min_area)) {
            pits.push_back(*pit);
        }
    }
    std::sort(pits.begin(), pits.end(),
              [](const Pit& a, const Pit& b) { return a.max_depth > b.max_depth; });
    for (std::size_t n = 0; n < pits.size(); ++n) pits[n].id = int(n + 1);
    return pits;
}

std::vector<RiverBottomPoint> RiverBottom(const ThicknessMap& map) {
    const MapGrid& g = map.grid;
    std::vector<RiverBottomPoint> river_bottom;
    for (int i = 0; i < g.n_x; ++i) {
        RiverBottomPoint point;
        point.x = g.X(i);
        for (int j = 0; j < g.n_theta; ++j) {
            const float t = map.at(i, j);
            if (std::isfinite(t) && !(t >= point.min_thickness)) {
                point.min_thickness = t;
                point.theta_deg = g.Theta(j) * kRadToDeg;
            }
        }
        river_bottom.push_back(point);
    }
    return river_bottom;
}

// Blocks of block_length × block_degrees, starting at the map's first slice edge and at θ = 0;
// block (b, s) is at b × sectors + s.
struct BlockLayout {
    double x0 = 0.0;
    int rows = 1;
    int sectors = 1;
};

BlockLayout LayBlocks(const MapGrid& g, const MetalLossParams& params) {
    BlockLayout layout;
    layout.x0 = g.x_start - 0.5 * g.dx;
    layout.rows = std::max(1, int(std::ceil(g.n_x * g.dx / params.block_length - 1e-9)));
    layout.sectors = std::max(1, int(std::lround(360.0 / params.block_degrees)));
    return layout;
}

// The blocks with their edges, no data yet.
std::vector<BlockMaximum> EmptyBlocks(const MapGrid& g, const BlockLayout& layout,
                                      double block_length) {
    const double x0 = layout.x0;
    const int sectors = layout.sectors;
    std::vector<BlockMaximum> blocks(std::size_t(layout.rows) * sectors);
    for (int b = 0; b < layout.rows; ++b) {
        for (int s = 0; s < sectors; ++s) {
            BlockMaximum& block = blocks[std::size_t(b) * sectors + s];
            block.x_min = x0 + b * block_length;
            block.x_max = std::min(x0 + (b + 1) * block_length, x0 + g.n_x * g.dx);
            block.theta_min = 360.0 * s / sectors;
            block.theta_max = 360.0 * (s + 1) / sectors;
        }
    }
    return blocks;
}

std::vector<BlockMaximum> BlockMaxima(const LossMap& loss, const MetalLossParams& params) {
    const MapGrid& g = loss.map.grid;
    const BlockLayout layout = LayBlocks(g, params);
    const int sectors = layout.sectors;
    std::vector<BlockMaximum> blocks = EmptyBlocks(g, layout, params.block_length);
    std::vector<std::size_t> measured(blocks.size(), 0), total(blocks.size(), 0);
    for (int i = 0; i < g.n_x; ++i) {
        const int b = std::min(layout.rows - 1, int((g.X(i) - layout.x0) / params.block_length));
        for (int j = 0; j < g.n_theta; ++j) {
            const int s = std::min(sectors - 1, int(g.Theta(j) / (2.0 * M_PI) * sectors));
            const std::size_t index = std::size_t(b) * sectors + s;
            ++total[index];
            const std::size_t k = g.Index(i, j);
            if (!std::isfinite(loss.map.thickness[k])) continue;
            ++measured[index];
            BlockMaximum& block = blocks[index];
            if (!(loss.Loss(k) <= block.max_depth)) {
                block.max_depth = loss.Loss(k);
                block.x = g.X(i);
                block.theta_deg = g.Theta(j) * kRadToDeg;
            }
        }
    }
    for (std::size_t index = 0; index < blocks.size(); ++index) {
        blocks[index].measured_share = total[index] ? double(measured[index]) / double(total[index]) : 0.0;
    }
    return blocks;
}

}  // namespace

MetalLossReport AnalyseMetalLoss(const ThicknessMap& map, const MetalLossParams& params) {
    params.Validate();
    CheckLossMap(map);
    MetalLossReport report;
    report.threshold = params.threshold;
    report.nominal_estimated = std::isnan(params.nominal);
    report.nominal = report.nominal_estimated ? RobustMode(map.thickness) : params.nominal;
    const LossMap loss{map, report.nominal};
    report.pits = FindPits(loss, params);
    report.river_bottom = RiverBottom(map);
    report.blocks = BlockMaxima(loss, params);
    return report;
}

std::string PitTableCsv(const MetalLossReport& report) {
    std::ostringstream out;
    out << "id,x_mm,theta_deg,max_depth_mm,min_remaining_mm,area_mm2,volume_mm3,axial_extent_mm,"
           "circumferential_extent_mm,pixels,side\n";
    for (const Pit& p : report.pits) {
        out << p.id << ',' << Number(p.x) << ',' << Number(p.theta_deg) << ',' << Number(p.max_depth)
            << ',' << Number(p.min_remaining) << ',' << Number(p.area) << ',' << Number(p.volume)
            << ',' << Number(p.axial_extent) << ',' << Number(p.circumferential_extent) << ','
            << p.pixels << ',' << LossSideName(p.side) << '\n';
    }
    return out.str();
}

std::string PitTableJson(const MetalLossReport& report) {
    std::ostringstream out;
    out << "{\"nominal_mm\": " << Number(report.nominal) << ", \"nominal_estimated\": "
        << (report.nominal_estimated ? "true" : "false") << ", \"threshold_mm\": "
        << Number(report.threshold) << ", \"pits\": [";
    for (std::size_t n = 0; n < report.pits.size(); ++n) {
        const Pit& p = report.pits[n];
        out << (n ? ", " : "") << "{\"id\": " << p.id << ", \"x_mm\": " << Number(p.x)
            << ", \"theta_deg\": " << Number(p.theta_deg) << ", \"max_depth_mm\": "
            << Number(p.max_depth) << ", \"min_remaining_mm\": " << Number(p.min_remaining)
            << ", \"area_mm2\": " << Number(p.area) << ", \"volume_mm3\": " << Number(p.volume)
            << ", \"axial_extent_mm\": " << Number(p.axial_extent)
            << ", \"circumferential_extent_mm\": " << Number(p.circumferential_extent)
            << ", \"pixels\": " << p.pixels << ", \"side\": \"" << LossSideName(p.side) << "\"}";
    }
    out << "]}\n";
    return out.str();
}

std::string RiverBottomCsv(const MetalLossReport& report) {
    std::ostringstream out;
    out << "x_mm,min_thickness_mm,theta_deg,loss_mm\n";
    for (const RiverBottomPoint& p : report.river_bottom) {
        out << Number(p.x) << ',' << Number(p.min_thickness) << ',' << Number(p.theta_deg) << ','
            << Number(report.nominal - p.min_thickness) << '\n';
    }
    return out.str();
}

std::string BlockMaximaCsv(const MetalLossReport& report) {
    std::ostringstream out;
    out << "x_min_mm,x_max_mm,theta_min_deg,theta_max_deg,max_depth_mm,x_mm,theta_deg,"
           "measured_share\n";
    for (const BlockMaximum& b : report.blocks) {
        const bool data = std::isfinite(b.max_depth);
        out << Number(b.x_min) << ',' << Number(b.x_max) << ',' << Number(b.theta_min) << ','
            << Number(b.theta_max) << ',' << Number(b.max_depth) << ',' << (data ? Number(b.x) : "")
            << ',' << (data ? Number(b.theta_deg) : "") << ',' << Number(b.measured_share, 4) << '\n';
    }
    return out.str();
}

}  // namespace pipewall
