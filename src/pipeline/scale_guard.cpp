#include "pipeline/detail/scale_guard.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipewall/error.h"
#include "pipewall/memory_limit.h"

namespace pipewall::detail {
namespace {

// Bytes a run holds per unit of its work, from peak RSS on the bundled sample and synth pipes
// (issue 13 commit): 205 MB for 300k points and 107k vertices, 421 MB with 849k vertices, 792 MB
// with 2.1M; 301 / 632 MB for a 583k-vertex mesh cast on 1.4M / 14.4M pixels. Rounded up, so that
// a run the guard lets through does not run out of memory later (the README's 20M-point run is
// estimated at 7.0 GB for its measured 5.2).
constexpr double kBytesPerInputPoint = 64.0;  // the cloud, its pipe-frame copy, the filters' trees
constexpr double kBytesPerPixel = 40.0;       // rays, hits, the map's layers, EXR and PNG buffers
constexpr double kBytesPerVertex = 350.0;     // mesh, OpenMesh clean-up, Embree BVH, wall points
// The marching cubes' corners are evaluated block by block and not kept: they cost time, not
// memory, and are reported only.
// DecimateWithinTolerance's peak per input triangle (output.mesh_tolerance), on top of the run:
// 370-382 B of resident growth for one R = 2400 wall section at t = 0.01-0.05
// (BM_Decimate_MarchingCubesWall, benchmarks/results/mesh_decimation.md); `pipewall run`'s peak
// RSS rose by 238 B per triangle decimated (both walls side by side; freed heap is reused).
// Rounded up.
constexpr double kBytesPerDecimatedTriangle = 400.0;
// A wall mesh has about two triangles per vertex (Euler: V - E + F = 0 for a pipe's open tube).
constexpr double kTrianglesPerVertex = 2.0;

// Shape of the sparse marching cubes on the same runs (RIMLS.md): the mean nearest-neighbour
// spacing is 0.65 √(area / points); 1.3 vertices per cell the surface crosses; 1.6-2.1 corners per
// crossed cell and cell of band (2 support radii, a support radius 0.84 × filter_scale spacings).
constexpr double kSpacingPerRootArea = 0.65;
constexpr double kSupportSpacings = 0.84;
constexpr double kVerticesPerSurfaceCell = 1.35;
constexpr double kCornersPerBandCell = 2.1;

std::string Number(double value) {
    char text[32];
    std::snprintf(text, sizeof text, "%.3g", value);
    return text;
}

std::string LimitText(const PipelineConfig& config, double limit_bytes) {
    std::string text = "limits.memory_gib = " + FormatGib(limit_bytes);
    if (std::isnan(config.limits.memory_gib)) {
        text += " (" + Number(100 * kDefaultMemoryShare) + " % of this machine's memory)";
    }
    return text;
}

void Refuse(const std::string& key, const std::string& what, double bytes,
            const PipelineConfig& config, const ScaleEstimate& estimate, const std::string& fix,
            const std::string& value) {
    throw ConfigError(key + ": " + what + " would need about " + FormatGib(bytes) + ", above " +
                      LimitText(config, estimate.limit_bytes) + "; " + fix +
                      " or raise limits.memory_gib, got " + value);
}

double MapBytes(const ScaleEstimate& e) {
    return e.input_points * kBytesPerInputPoint + e.map_pixels * kBytesPerPixel +
           e.vertices * kBytesPerVertex;
}

// The map key a user would change: the one that was set, else the step both derive from.
std::string MapKey(const PipelineConfig& config, std::string& value) {
    if (!std::isnan(config.map.dtheta_deg) && std::isnan(config.map.dx)) {
        value = Number(config.map.dtheta_deg);
        return "map.dtheta_deg";
    }
    value = std::isnan(config.map.dx) ? "the default" : Number(config.map.dx);
    return "map.dx";
}

// The written meshes are decimated last, both walls side by side, while the map and the full meshes
// are still held.
void CheckDecimationBytes(const PipelineConfig& config, ScaleEstimate& estimate) {
    if (estimate.decimated_triangles == 0.0) return;
    const double bytes =
        MapBytes(estimate) + estimate.decimated_triangles * kBytesPerDecimatedTriangle;
    estimate.peak_bytes = std::max(estimate.peak_bytes, bytes);
    if (bytes <= estimate.limit_bytes) return;
    Refuse("output.mesh_tolerance",
           "decimating about " + Number(estimate.decimated_triangles) + " wall triangles", bytes,
           config, estimate, "write the meshes in full (0)", Number(config.output.mesh_tolerance));
}

void CheckMapBytes(const PipelineConfig& config, double n_x, double n_theta,
                   ScaleEstimate& estimate) {
    estimate.map_pixels = n_x * n_theta;
    const double bytes = MapBytes(estimate);
    estimate.peak_bytes = std::max(estimate.peak_bytes, bytes);
    if (bytes > estimate.limit_bytes) {
        std::string value;
        const std::string key = MapKey(config, value);
        Refuse(key,
               "a map of " + Number(n_x) + " x " + Number(n_theta) + " = " + Number(n_x * n_theta) +
                   " pixels",
               bytes, config, estimate, "coarsen map.dx / map.dtheta_deg", value);
    }
    CheckDecimationBytes(config, estimate);
}

}  // namespace

bool Decimates(const PipelineConfig& config) {
    return config.output.meshes && config.output.mesh_tolerance > 0.0;
}

PipeExtent MeasureExtent(const std::vector<const std::vector<Eigen::Vector3f>*>& clouds) {
    PipeExtent extent;
    extent.x_min = std::numeric_limits<double>::infinity();
    extent.x_max = -std::numeric_limits<double>::infinity();
    std::size_t total = 0;
    for (const auto* cloud : clouds) total += cloud->size();
    extent.points = static_cast<double>(total);
    // Radii of an even sample: percentiles need no more than this.
    const std::size_t stride = std::max<std::size_t>(1, total / 100000);
    std::vector<double> radii;
    std::size_t k = 0;
    for (const auto* cloud : clouds) {
        for (const auto& p : *cloud) {
            extent.x_min = std::min(extent.x_min, double(p.x()));
            extent.x_max = std::max(extent.x_max, double(p.x()));
            if (k++ % stride == 0) radii.push_back(std::hypot(double(p.y()), double(p.z())));
        }
    }
    if (radii.empty()) return PipeExtent{};
    const auto quantile = [&](double q) {
        const auto at = radii.begin() + static_cast<std::ptrdiff_t>(q * (radii.size() - 1));
        std::nth_element(radii.begin(), at, radii.end());
        return *at;
    };
    extent.mid_radius = quantile(0.5);
    extent.outer_radius = quantile(0.9);
    return extent;
}

nlohmann::json ScaleEstimateJson(const ScaleEstimate& e) {
    constexpr double kGib = 1024.0 * 1024.0 * 1024.0;
    return {{"limit_gib", e.limit_bytes / kGib},
            {"input_points", e.input_points},
            {"map_pixels", e.map_pixels},
            {"surface_points", e.surface_points},
            {"cell_size", e.cell_size},
            {"marching_cubes_corners", e.mc_corners},
            {"vertices", e.vertices},
            {"decimated_triangles", e.decimated_triangles},
            {"peak_gib", e.peak_bytes / kGib}};
}

void CheckMapScale(const PipelineConfig& config, const PipeExtent& extent, double default_dx,
                   ScaleEstimate& estimate) {
    const MapConfig& map = config.map;
    const double x_min = std::isnan(map.x_min) ? extent.x_min : map.x_min;
    const double x_max = std::isnan(map.x_max) ? extent.x_max : map.x_max;
    const double dx = std::isnan(map.dx) ? default_dx : map.dx;
    const double radius = std::max(extent.outer_radius, 1e-9);
    const double dtheta_deg = std::isnan(map.dtheta_deg) ? dx / radius * 180.0 / M_PI
                                                         : map.dtheta_deg;
    CheckMapBytes(config, std::max(1.0, std::floor((x_max - x_min) / dx)),
                  std::max(1.0, std::round(360.0 / dtheta_deg)), estimate);
}

void CheckMapGrid(const PipelineConfig& config, const MapGrid& grid, ScaleEstimate& estimate) {
    CheckMapBytes(config, grid.n_x, grid.n_theta, estimate);
}

void CheckReconstructionScale(const PipelineConfig& config, const PipeExtent& filtered,
                              ScaleEstimate& estimate) {
    const ReconstructionParams& r = config.reconstruction;
    const double length = std::max(filtered.x_max - filtered.x_min, 0.0);
    // Both walls, each about 2π r L, at the radius half-way between them.
    const double area = 2.0 * 2.0 * M_PI * filtered.mid_radius * length;
    const double spacing =
        filtered.points > 0 ? kSpacingPerRootArea * std::sqrt(area / filtered.points) : 0.0;
    if (!(area > 0.0) || !(spacing > 0.0)) return;  // the reconstruction refuses such points
    std::string key, value;
    double cell = 0.0;
    if (r.grid_resolution > 0) {
        key = "reconstruction.grid_resolution";
        value = std::to_string(r.grid_resolution);
        cell = std::max(length, 2.0 * filtered.outer_radius) / r.grid_resolution;
    } else if (!std::isnan(r.cell_size)) {
        key = "reconstruction.cell_size";
        value = Number(r.cell_size);
        cell = r.cell_size;
    } else {
        key = "reconstruction.cell_size_spacing";
        value = Number(r.cell_size_spacing);
        cell = r.cell_size_spacing * spacing;
    }
    const double surface_cells = area / (cell * cell);
    const double support = kSupportSpacings * r.rimls.filter_scale * spacing;
    const double band = std::max(2.0 * r.marching_cubes.band_fraction * support, cell * std::sqrt(3.0));
    estimate.surface_points = filtered.points;
    estimate.cell_size = cell;
    estimate.vertices = kVerticesPerSurfaceCell * surface_cells;
    estimate.mc_corners = kCornersPerBandCell * surface_cells * (band / cell + 1.0);
    if (Decimates(config)) estimate.decimated_triangles = kTrianglesPerVertex * estimate.vertices;
    const double bytes =
        estimate.input_points * kBytesPerInputPoint + estimate.vertices * kBytesPerVertex;
    estimate.peak_bytes = std::max(estimate.peak_bytes, bytes);
    if (bytes > estimate.limit_bytes) {
        Refuse(key,
               "marching cubes at " + Number(cell) + " mm cells (about " +
                   Number(estimate.mc_corners) + " corners and " + Number(estimate.vertices) +
                   " vertices for " + Number(filtered.points) + " points)",
               bytes, config, estimate, "coarsen the cells", value);
    }
    CheckDecimationBytes(config, estimate);
}

}  // namespace pipewall::detail
