#include "pipewall/map/thickness_map.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/format.h"
#include "pipewall/map/map_regions.h"
#include "pipewall/error.h"

namespace pipewall {

MapGrid GridCovering(double x_min, double x_max, double dx, double dtheta_deg) {
    if (!(dx > 0.0) || !std::isfinite(dx)) {
        throw ConfigError("map: dx must be > 0, got " + detail::FormatNumber(dx));
    }
    if (!(dtheta_deg > 0.0) || !std::isfinite(dtheta_deg)) {
        throw ConfigError("map: dtheta_deg must be > 0, got " + detail::FormatNumber(dtheta_deg));
    }
    // The tolerance keeps a range that is an exact multiple of dx in floating point (1.5 / 0.5)
    // from losing its last slice to rounding.
    const double slices = std::floor((x_max - x_min) / dx + 1e-9);
    if (!std::isfinite(x_min) || !std::isfinite(x_max) || !(slices >= 1.0) ||
        slices > std::numeric_limits<int>::max()) {
        throw ConfigError("map: x range must be at least dx = " + detail::FormatNumber(dx) +
                          " long, got [" + detail::FormatNumber(x_min) + ", " +
                          detail::FormatNumber(x_max) + "]");
    }
    MapGrid grid;
    grid.dx = dx;
    grid.n_x = static_cast<int>(slices);
    // Rows at the slice centres, the leftover (< dx) split evenly between both ends; for an
    // exact multiple this is x_min + dx/2.
    grid.x_start = x_min + 0.5 * (x_max - x_min - (grid.n_x - 1) * dx);
    const double columns = std::round(360.0 / dtheta_deg);
    if (columns > std::numeric_limits<int>::max()) {
        throw ConfigError("map: dtheta_deg gives more than 2^31 columns (360 / dtheta_deg), got " +
                          detail::FormatNumber(dtheta_deg));
    }
    grid.n_theta = std::max(1, static_cast<int>(columns));
    return grid;
}

void ValidateGrid(const MapGrid& grid, const std::string& where) {
    if (!(grid.dx > 0.0) || !std::isfinite(grid.dx)) {
        throw ConfigError(where + ": grid dx must be > 0, got " + detail::FormatNumber(grid.dx));
    }
    if (!std::isfinite(grid.x_start)) {
        throw ConfigError(where + ": grid x_start must be finite, got " +
                          detail::FormatNumber(grid.x_start));
    }
    if (grid.n_x < 1) {
        throw ConfigError(where + ": grid n_x must be >= 1, got " + std::to_string(grid.n_x));
    }
    if (grid.n_theta < 1) {
        throw ConfigError(where + ": grid n_theta must be >= 1, got " +
                          std::to_string(grid.n_theta));
    }
}

bool BilinearTapsAt(const MapGrid& grid, double x, double theta, BilinearTaps& taps) {
    constexpr double kTolerance = 1e-9;
    const double u = (x - grid.x_start) / grid.dx;
    if (!(u >= -kTolerance && u <= (grid.n_x - 1) + kTolerance)) return false;
    const int i0 = std::clamp(static_cast<int>(std::floor(u)), 0, std::max(0, grid.n_x - 2));
    const double fu = grid.n_x == 1 ? 0.0 : std::clamp(u - i0, 0.0, 1.0);
    const double w = theta / grid.dtheta();
    const double wf = std::floor(w);
    const double fw = w - wf;
    const int j0 = static_cast<int>(((static_cast<long long>(wf) % grid.n_theta) + grid.n_theta) %
                                    grid.n_theta);
    const int j1 = (j0 + 1) % grid.n_theta;
    const int i1 = std::min(i0 + 1, grid.n_x - 1);
    taps.index[0] = grid.Index(i0, j0);
    taps.index[1] = grid.Index(i0, j1);
    taps.index[2] = grid.Index(i1, j0);
    taps.index[3] = grid.Index(i1, j1);
    taps.weight[0] = (1 - fu) * (1 - fw);
    taps.weight[1] = (1 - fu) * fw;
    taps.weight[2] = fu * (1 - fw);
    taps.weight[3] = fu * fw;
    return true;
}

const char* PixelSourceName(PixelSource source) {
    switch (source) {
        case PixelSource::kNoData: return "no data";
        case PixelSource::kMeasured: return "measured";
        case PixelSource::kHoleFilled: return "hole-filled";
        case PixelSource::kOutsideCoverage: return "outside coverage";
    }
    return "unknown";
}

ThicknessMap ThicknessMap::Empty(const MapGrid& grid, bool with_radii) {
    ValidateGrid(grid, "map");
    const float nan = std::numeric_limits<float>::quiet_NaN();
    ThicknessMap map;
    map.grid = grid;
    map.thickness.assign(grid.size(), nan);
    if (with_radii) {
        map.inner_radius.assign(grid.size(), nan);
        map.outer_radius.assign(grid.size(), nan);
    }
    map.filled.assign(grid.size(), 0);
    return map;
}

void RequireRadiusLayers(const ThicknessMap& map, const std::string& where) {
    const std::size_t n = map.grid.size();
    if (map.thickness.size() != n || map.inner_radius.size() != n || map.outer_radius.size() != n) {
        throw InputError(where + ": the map needs thickness, inner_radius and outer_radius layers of " +
                         std::to_string(n) + " pixels, got " + std::to_string(map.thickness.size()) +
                         ", " + std::to_string(map.inner_radius.size()) + ", " +
                         std::to_string(map.outer_radius.size()));
    }
}

MapStats ComputeMapStats(const ThicknessMap& map) {
    ValidateGrid(map.grid, "map");
    if (map.thickness.size() != map.grid.size()) {
        throw InputError(
            "map: thickness layer must have n_x * n_theta = " + std::to_string(map.grid.size()) +
            " values, got " + std::to_string(map.thickness.size()));
    }
    MapStats stats;
    stats.pixels = map.thickness.size();
    double sum = 0.0;
    double lo = std::numeric_limits<double>::infinity();
    double hi = -std::numeric_limits<double>::infinity();
    for (const float v : map.thickness) {
        if (!std::isfinite(v)) continue;
        ++stats.finite;
        sum += v;
        lo = std::min(lo, static_cast<double>(v));
        hi = std::max(hi, static_cast<double>(v));
    }
    stats.coverage = static_cast<double>(stats.finite) / static_cast<double>(stats.pixels);
    if (stats.finite > 0) {
        stats.min = lo;
        stats.mean = sum / static_cast<double>(stats.finite);
        stats.max = hi;
    }
    stats.hole_count = LabelNanRegions(map.grid, map.thickness).pixels.size();
    return stats;
}

}  // namespace pipewall
