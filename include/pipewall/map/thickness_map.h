#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

namespace pipewall {

/// The (x, θ) sampling grid of a 2.5D map (DESIGN §3). Row i is at x_i = x_start + i·dx, column j
/// at θ_j = j·dtheta (radians, θ = atan2(z, y)); n_theta·dtheta covers the full turn, so column
/// n_theta wraps to column 0.
struct MapGrid {
    /// Axial position of row 0, mm: the centre of the first slice, not its lower edge.
    double x_start = 0.0;
    /// Axial step, mm, > 0.
    double dx = 0.5;
    /// Number of rows, >= 1.
    int n_x = 0;
    /// Number of columns, >= 1; dtheta = 2π / n_theta.
    int n_theta = 0;

    double dtheta() const { return 2.0 * M_PI / n_theta; }
    double X(int i) const { return x_start + i * dx; }
    double Theta(int j) const { return j * dtheta(); }
    std::size_t size() const { return static_cast<std::size_t>(n_x) * n_theta; }
    std::size_t Index(int i, int j) const { return static_cast<std::size_t>(i) * n_theta + j; }
    bool operator==(const MapGrid& o) const {
        return x_start == o.x_start && dx == o.dx && n_x == o.n_x && n_theta == o.n_theta;
    }
    bool operator!=(const MapGrid& o) const { return !(*this == o); }
};

/// The grid whose rows sit at the centres of the dx-wide slices of [x_min, x_max] (so no ray runs
/// exactly along an open mesh's end edge) and whose angular step is the one nearest to
/// `dtheta_deg` that divides the full turn. Throws ConfigError when dx <= 0, dtheta_deg <= 0 or
/// x_max - x_min < dx.
MapGrid GridCovering(double x_min, double x_max, double dx, double dtheta_deg);

/// The four pixels of a grid around (x, θ) and their bilinear weights in (x, θ), θ wrapping
/// around; weights of 0 mark taps that do not count.
struct BilinearTaps {
    std::size_t index[4] = {0, 0, 0, 0};
    double weight[4] = {0.0, 0.0, 0.0, 0.0};
};

/// Fills `taps` for (x, θ) on `grid` (θ in radians, any value) and returns true, or returns false
/// when x lies outside the rows' range [X(0), X(n_x − 1)] (x on the first or last row counts as
/// inside, despite rounding in (x − x0)/dx).
bool BilinearTapsAt(const MapGrid& grid, double x, double theta, BilinearTaps& taps);

/// Throws ConfigError naming `where` unless the grid has positive steps and counts.
void ValidateGrid(const MapGrid& grid, const std::string& where);

/// Where a pixel's thickness comes from (the `provenance` layer; stored as these codes).
enum class PixelSource : std::uint8_t {
    kNoData = 0,           ///< the ray did not meet an inner and then an outer wall
    kMeasured = 1,         ///< both walls hit where scan points support them
    kHoleFilled = 2,       ///< interpolated by hole filling
    kOutsideCoverage = 3,  ///< the surfaces were hit, but no scan point of a wall lies near the hit
};

/// "no data", "measured", "hole-filled" or "outside coverage".
const char* PixelSourceName(PixelSource source);

/// A 2.5D wall-thickness map: float32 layers on a MapGrid, row-major (rows x, columns θ).
/// NaN means no data. Layers that a producer does not have are left empty.
struct ThicknessMap {
    MapGrid grid;
    /// Radial wall thickness (outer − inner radius), mm.
    std::vector<float> thickness;
    /// Distance from the axis to the inner / outer wall along each ray, mm.
    std::vector<float> inner_radius;
    std::vector<float> outer_radius;
    /// 1 where `thickness` was filled by hole filling rather than measured; empty or grid.size().
    std::vector<std::uint8_t> filled;
    /// 1 where the source has a known hole (synth ground truth); empty or grid.size().
    std::vector<std::uint8_t> hole_mask;
    /// Normal (minimum) thickness: the distance from the inner wall point to the nearest point of
    /// the outer wall, mm (<= `thickness`); empty or grid.size().
    std::vector<float> normal_thickness;
    /// One standard deviation of `thickness`, mm, estimated from the scan; empty or grid.size().
    std::vector<float> sigma;
    /// PixelSource codes; empty or grid.size().
    std::vector<std::uint8_t> provenance;
    /// Free-form provenance written into file headers: units, frame, mode, config hash, version.
    std::map<std::string, std::string> metadata;

    /// A map of `grid` with `thickness` (and, with `with_radii`, both radius layers) set to NaN
    /// and `filled` set to 0; `hole_mask` stays empty (only synth ground truth has one).
    /// Throws ConfigError for an invalid grid.
    static ThicknessMap Empty(const MapGrid& grid, bool with_radii);

    float& at(int i, int j) { return thickness[grid.Index(i, j)]; }
    float at(int i, int j) const { return thickness[grid.Index(i, j)]; }
};

/// Throws InputError naming `where` unless the map has grid-sized thickness and radius layers, as
/// the steps that rebuild wall hits (the axis point plus its radius along the ray) need.
void RequireRadiusLayers(const ThicknessMap& map, const std::string& where);

/// Summary statistics of a map's measured (finite) thickness.
struct MapStats {
    std::size_t pixels = 0;
    std::size_t finite = 0;
    double coverage = 0.0;  ///< finite / pixels
    double min = std::numeric_limits<double>::quiet_NaN();
    double mean = std::numeric_limits<double>::quiet_NaN();
    double max = std::numeric_limits<double>::quiet_NaN();
    /// Connected regions of NaN pixels (8-connected, θ wraps around).
    std::size_t hole_count = 0;
};

/// Statistics of `map.thickness`. Throws InputError when the layer does not match the grid.
MapStats ComputeMapStats(const ThicknessMap& map);

}  // namespace pipewall
