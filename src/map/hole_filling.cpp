#include "pipewall/map/hole_filling.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "core/format.h"
#include "pipewall/map/map_regions.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

void CheckLayerSize(std::size_t size, std::size_t expected, const char* layer) {
    if (size != 0 && size != expected) {
        throw InputError(std::string("hole_filling: layer ") + layer + " must be empty or have " +
                         std::to_string(expected) + " values, got " + std::to_string(size));
    }
}

double ReferenceRadius(const ThicknessMap& map, const HoleFillParams& params) {
    if (params.reference_radius > 0.0) return params.reference_radius;
    std::vector<float> radii;
    radii.reserve(map.outer_radius.size());
    for (const float r : map.outer_radius) {
        if (std::isfinite(r) && r > 0.0f) radii.push_back(r);
    }
    if (radii.empty()) {
        throw ConfigError(
            "hole_filling.reference_radius: must be > 0 when the map has no measured "
            "outer_radius layer, got " +
            detail::FormatNumber(params.reference_radius));
    }
    const auto middle = radii.begin() + static_cast<std::ptrdiff_t>(radii.size() / 2);
    std::nth_element(radii.begin(), middle, radii.end());
    return *middle;
}

// Diameter of a region as the larger of its axial and circumferential extents, counted in whole
// pixels (a single-pixel hole is dx by r·dθ wide). The circumferential extent is the full turn
// minus the largest run of columns the region does not touch, so a hole straddling θ = 0 is as
// wide as it looks on the pipe, not almost 2π.
double RegionDiameter(const MapGrid& grid, const std::vector<std::size_t>& pixels, double radius) {
    int row_min = grid.n_x;
    int row_max = -1;
    std::vector<int> columns;
    columns.reserve(pixels.size());
    for (const std::size_t p : pixels) {
        const int i = static_cast<int>(p / grid.n_theta);
        row_min = std::min(row_min, i);
        row_max = std::max(row_max, i);
        columns.push_back(static_cast<int>(p % grid.n_theta));
    }
    std::sort(columns.begin(), columns.end());
    columns.erase(std::unique(columns.begin(), columns.end()), columns.end());
    int largest_gap = columns.front() + grid.n_theta - columns.back() - 1;
    for (std::size_t k = 1; k < columns.size(); ++k) {
        largest_gap = std::max(largest_gap, columns[k] - columns[k - 1] - 1);
    }
    const int column_extent = grid.n_theta - largest_gap;
    const double axial = (row_max - row_min + 1) * grid.dx;
    const double circumferential = column_extent * grid.dtheta() * radius;
    return std::max(axial, circumferential);
}

// Kernel-weighted mean of the finite neighbours of `p` in `layer`; NaN when there are none.
float NeighbourMean(const MapGrid& grid, const std::vector<float>& layer, std::size_t p) {
    double weighted = 0.0;
    double weights = 0.0;
    ForEachNeighbour(grid, static_cast<int>(p / grid.n_theta),
                             static_cast<int>(p % grid.n_theta), [&](std::size_t q, double k) {
                                 if (std::isfinite(layer[q])) {
                                     weighted += k * layer[q];
                                     weights += k;
                                 }
                             });
    return weights > 0.0 ? static_cast<float>(weighted / weights)
                         : std::numeric_limits<float>::quiet_NaN();
}

// A filled hole is as uncertain as the measured ring around it plus how much the wall varies along
// that ring: the fill interpolates the ring, and a ring that differs from itself says the wall it
// surrounds may differ from it too.
void SetFilledSigma(ThicknessMap& map, const std::vector<std::size_t>& region) {
    const MapGrid& grid = map.grid;
    double sum = 0.0, sum2 = 0.0, variance_sum = 0.0;
    std::size_t ring = 0;
    std::vector<std::size_t> seen;
    for (const std::size_t p : region) {
        ForEachNeighbour(grid, static_cast<int>(p / grid.n_theta),
                                 static_cast<int>(p % grid.n_theta), [&](std::size_t q, double) {
            if (map.filled[q] || !std::isfinite(map.thickness[q]) || !std::isfinite(map.sigma[q]))
                return;
            seen.push_back(q);
        });
    }
    std::sort(seen.begin(), seen.end());
    seen.erase(std::unique(seen.begin(), seen.end()), seen.end());
    for (const std::size_t q : seen) {
        sum += map.thickness[q];
        sum2 += double{map.thickness[q]} * map.thickness[q];
        variance_sum += double{map.sigma[q]} * map.sigma[q];
        ++ring;
    }
    const float nan = std::numeric_limits<float>::quiet_NaN();
    float sigma = nan;
    if (ring > 0) {
        const double mean = sum / ring;
        const double spread = ring > 1 ? std::max(0.0, (sum2 - ring * mean * mean) / (ring - 1)) : 0.0;
        sigma = static_cast<float>(std::sqrt(variance_sum / ring + spread));
    }
    for (const std::size_t p : region)
        if (map.filled[p]) map.sigma[p] = sigma;
}

// Throws InputError unless every layer the fill reads or writes fits the grid.
void CheckLayers(const ThicknessMap& map) {
    const MapGrid& grid = map.grid;
    if (map.thickness.size() != grid.size()) {
        throw InputError("hole_filling: thickness layer must have n_x * n_theta = " +
                         std::to_string(grid.size()) + " values, got " +
                         std::to_string(map.thickness.size()));
    }
    CheckLayerSize(map.inner_radius.size(), grid.size(), "inner_radius");
    CheckLayerSize(map.outer_radius.size(), grid.size(), "outer_radius");
    CheckLayerSize(map.filled.size(), grid.size(), "filled");
    CheckLayerSize(map.sigma.size(), grid.size(), "sigma");
}

// The regions narrow enough to fill, and all of their pixels.
struct SmallHoles {
    std::vector<int> regions;
    std::vector<std::size_t> pixels;
};

SmallHoles SelectSmallHoles(const MapGrid& grid, const MapRegions& regions, double radius,
                            double max_diameter) {
    SmallHoles holes;
    for (std::size_t r = 0; r < regions.pixels.size(); ++r) {
        if (RegionDiameter(grid, regions.pixels[r], radius) < max_diameter) {
            holes.regions.push_back(static_cast<int>(r));
            holes.pixels.insert(holes.pixels.end(), regions.pixels[r].begin(),
                                regions.pixels[r].end());
        }
    }
    return holes;
}

// What one sweep does to the pending pixels: those with a known neighbour get `values`, the
// others wait for a later sweep. Kept across sweeps to reuse its buffers.
struct Sweep {
    std::vector<std::size_t> ready;
    std::vector<float> values;
    std::vector<std::size_t> still_pending;
};

void PlanSweep(const MapGrid& grid, const std::vector<float>& thickness,
               const std::vector<std::size_t>& pending, Sweep& sweep) {
    sweep.ready.clear();
    sweep.values.clear();
    sweep.still_pending.clear();
    for (const std::size_t p : pending) {
        const float v = NeighbourMean(grid, thickness, p);
        if (std::isfinite(v)) {
            sweep.ready.push_back(p);
            sweep.values.push_back(v);
        } else {
            sweep.still_pending.push_back(p);
        }
    }
}

// Writes a planned sweep into the map: the thickness, the `filled` mark and the radius layers,
// whose values are all taken from the map before the sweep.
void ApplySweep(ThicknessMap& map, const std::vector<std::vector<float>*>& radius_layers,
                const Sweep& sweep) {
    std::vector<std::vector<float>> radius_values(radius_layers.size());
    for (std::size_t l = 0; l < radius_layers.size(); ++l) {
        const std::vector<float>& layer = *radius_layers[l];
        for (const std::size_t p : sweep.ready) {
            // A radius measured where the thickness is missing (one wall hit) is kept.
            radius_values[l].push_back(std::isfinite(layer[p]) ? layer[p]
                                                               : NeighbourMean(map.grid, layer, p));
        }
    }
    for (std::size_t k = 0; k < sweep.ready.size(); ++k) {
        map.thickness[sweep.ready[k]] = sweep.values[k];
        map.filled[sweep.ready[k]] = 1;
        for (std::size_t l = 0; l < radius_layers.size(); ++l) {
            (*radius_layers[l])[sweep.ready[k]] = radius_values[l][k];
        }
    }
}

}  // namespace

void HoleFillParams::Validate() const {
    if (!(max_diameter > 0.0) || !std::isfinite(max_diameter)) {
        throw ConfigError("hole_filling.max_diameter: must be > 0, got " +
                          detail::FormatNumber(max_diameter));
    }
    if (std::isnan(reference_radius) || std::isinf(reference_radius)) {
        throw ConfigError("hole_filling.reference_radius: must be finite (<= 0 = automatic), got " +
                          detail::FormatNumber(reference_radius));
    }
    if (max_iterations < 1) {
        throw ConfigError("hole_filling.max_iterations: must be >= 1, got " +
                          std::to_string(max_iterations));
    }
}

HoleFillReport FillHoles(ThicknessMap& map, const HoleFillParams& params) {
    params.Validate();
    ValidateGrid(map.grid, "hole_filling");
    CheckLayers(map);
    const MapGrid& grid = map.grid;
    const double radius = ReferenceRadius(map, params);
    if (map.filled.empty()) map.filled.assign(grid.size(), 0);

    const MapRegions regions = LabelNanRegions(grid, map.thickness);
    HoleFillReport report;
    report.holes_total = regions.pixels.size();
    SmallHoles small_holes = SelectSmallHoles(grid, regions, radius, params.max_diameter);

    std::vector<std::vector<float>*> radius_layers;
    if (!map.inner_radius.empty()) radius_layers.push_back(&map.inner_radius);
    if (!map.outer_radius.empty()) radius_layers.push_back(&map.outer_radius);

    // Jacobi sweeps: every value of a sweep is computed from the previous sweep's map and written
    // only after the sweep (the paper's temporary and normalisation maps), so the result does not
    // depend on the visiting order. A pixel keeps the value of the sweep that first reaches it.
    std::vector<std::size_t> pending = std::move(small_holes.pixels);
    Sweep sweep;
    while (!pending.empty() && report.iterations < params.max_iterations) {
        PlanSweep(grid, map.thickness, pending, sweep);
        // A "small" region with no known pixel around it (the whole map is empty) stays a hole.
        if (sweep.ready.empty()) break;
        ApplySweep(map, radius_layers, sweep);
        report.pixels_filled += sweep.ready.size();
        ++report.iterations;
        pending.swap(sweep.still_pending);
    }

    for (const int r : small_holes.regions) {
        const auto& pixels = regions.pixels[static_cast<std::size_t>(r)];
        if (!map.sigma.empty()) SetFilledSigma(map, pixels);
        if (std::all_of(pixels.begin(), pixels.end(),
                        [&](std::size_t p) { return std::isfinite(map.thickness[p]); })) {
            ++report.holes_filled;
        }
    }
    return report;
}

}  // namespace pipewall
