#include "pipewall/recon/uncertainty.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "core/point_grid.h"
#include "pipewall/error.h"

namespace pipewall {

namespace {

constexpr const char* kWhere = "recon.uncertainty";
// Below this effective count the local scatter says little; the wall's noise stands in.
constexpr double kMinCountForScatter = 3.0;

// Weighted statistics of one hit's neighbouring points: their radial offsets from the surface.
struct HitStats {
    float count = 0.0f;    // effective count (Σφ)² / Σφ²
    float offset = 0.0f;   // φ-weighted mean offset, mm
    float scatter = std::numeric_limits<float>::quiet_NaN();  // φ-weighted std, mm
};

// The wall's radius at (x, θ), bilinear over the finite taps of its layer; NaN when none is.
double SurfaceRadius(const MapGrid& grid, const std::vector<float>& radius, double x, double theta) {
    BilinearTaps taps;
    if (!BilinearTapsAt(grid, x, theta, taps)) return std::numeric_limits<double>::quiet_NaN();
    double sum = 0.0, weights = 0.0;
    for (int t = 0; t < 4; ++t) {
        const float r = radius[taps.index[t]];
        if (taps.weight[t] > 0.0 && std::isfinite(r)) {
            sum += taps.weight[t] * r;
            weights += taps.weight[t];
        }
    }
    return weights > 0.0 ? sum / weights : std::numeric_limits<double>::quiet_NaN();
}

// The statistics of every measured pixel's hit on one wall.
std::vector<HitStats> WallHitStats(const ThicknessMap& map, const std::vector<float>& radius,
                                   const PointCloud& cloud, double support, const char* wall) {
    const detail::PointGrid grid = detail::WallPointGrid(cloud, support, kWhere, wall);
    const MapGrid& g = map.grid;
    // Each point's radial offset from the surface, once: every hit within a support reuses it.
    std::vector<float> offsets(cloud.points.size());
    tbb::parallel_for(std::size_t{0}, cloud.points.size(), [&](std::size_t q) {
        const Eigen::Vector3d p = cloud.points[q].cast<double>();
        const double surface = SurfaceRadius(g, radius, p.x(), std::atan2(p.z(), p.y()));
        offsets[q] = static_cast<float>(std::hypot(p.y(), p.z()) - surface);
    });
    std::vector<Eigen::Vector4f> points = detail::PointsInCellOrder(grid, cloud, offsets);
    // A point without an offset (off the map) sits at NaN with offset 0: its weight comes out 0,
    // so the loop below needs no branch (a third of the points tested fall inside the support, a
    // branch per point was mispredicted at that rate).
    for (Eigen::Vector4f& point : points)
        if (!std::isfinite(point.w()))
            point << Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()), 0.0f;
    const bool has_filled = map.filled.size() == g.size();
    const double support2 = support * support;
    std::vector<HitStats> stats(g.size());
    tbb::parallel_for(tbb::blocked_range<int>(0, g.n_x), [&](const tbb::blocked_range<int>& rows) {
        detail::PointGrid::BoxCache cache;
        for (int i = rows.begin(); i != rows.end(); ++i) {
            for (int j = 0; j < g.n_theta; ++j) {
                const std::size_t k = g.Index(i, j);
                if (!std::isfinite(map.thickness[k]) || (has_filled && map.filled[k])) continue;
                const double r = radius[k];
                if (!std::isfinite(r)) continue;
                const Eigen::Vector3d hit(g.X(i), r * std::cos(g.Theta(j)), r * std::sin(g.Theta(j)));
                double sw = 0.0, sw2 = 0.0, swe = 0.0, swe2 = 0.0;
                grid.ForEachCellInBox(
                    hit.array() - support, hit.array() + support, cache,
                    [&](std::uint32_t begin, std::uint32_t end) {
                        for (std::uint32_t q = begin; q < end; ++q) {
                            const double d2 =
                                (points[q].head<3>().cast<double>() - hit).squaredNorm();
                            // 0 beyond the support (and for a NaN point): adds exact zeros.
                            const double u = std::max(0.0, 1.0 - d2 / support2);
                            const double e = points[q].w();
                            const double w = (u * u) * (u * u);
                            sw += w;
                            sw2 += w * w;
                            swe += w * e;
                            swe2 += w * e * e;
                        }
                    });
                if (!(sw > 0.0)) continue;
                HitStats& s = stats[k];
                s.count = static_cast<float>(sw * sw / sw2);
                s.offset = static_cast<float>(swe / sw);
                if (s.count >= kMinCountForScatter) {
                    // Bessel's correction for the effective count.
                    const double var = std::max(0.0, swe2 / sw - (swe / sw) * (swe / sw));
                    s.scatter = static_cast<float>(std::sqrt(var * s.count / (s.count - 1.0)));
                }
            }
        }
    });
    return stats;
}

// The upper median (NaN when empty); reorders `values`.
double Median(std::vector<float>& values) {
    if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
    const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), middle, values.end());
    return *middle;
}

double MedianScatter(const std::vector<HitStats>& stats) {
    std::vector<float> values;
    for (const HitStats& s : stats)
        if (std::isfinite(s.scatter)) values.push_back(s.scatter);
    return Median(values);
}

// Variance of one wall's hit; a hit without a point in its support has the wall noise of a
// single point.
double HitVariance(const HitStats& s, double noise) {
    const double scatter = std::isfinite(s.scatter) ? std::max<double>(s.scatter, noise) : noise;
    const double count = std::max(1.0, double{s.count});
    return scatter * scatter / count + double{s.offset} * s.offset;
}

}  // namespace

void UncertaintyParams::Validate() const {
    const auto check = [](double value, const char* key) {
        if (!(value > 0.0) || !std::isfinite(value))
            throw ConfigError(std::string(kWhere) + ": " + key + " must be > 0, got " +
                              std::to_string(value));
    };
    check(inner_support_radius, "inner_support_radius");
    check(outer_support_radius, "outer_support_radius");
}

UncertaintyReport EstimateThicknessSigma(ThicknessMap& map, const PointCloud& inner_points,
                                         const PointCloud& outer_points,
                                         const UncertaintyParams& params) {
    params.Validate();
    ValidateGrid(map.grid, kWhere);
    RequireRadiusLayers(map, kWhere);
    const std::size_t n = map.grid.size();
    const std::vector<HitStats> inner = WallHitStats(map, map.inner_radius, inner_points,
                                                     params.inner_support_radius, "inner");
    const std::vector<HitStats> outer = WallHitStats(map, map.outer_radius, outer_points,
                                                     params.outer_support_radius, "outer");
    UncertaintyReport report;
    report.inner_noise = MedianScatter(inner);
    report.outer_noise = MedianScatter(outer);
    // A scan too sparse for any local scatter has no noise estimate; σ stays unknown (NaN).
    map.sigma.assign(n, std::numeric_limits<float>::quiet_NaN());
    if (!std::isfinite(report.inner_noise) || !std::isfinite(report.outer_noise)) return report;
    const bool has_filled = map.filled.size() == n;
    std::vector<float> values;
    for (std::size_t k = 0; k < n; ++k) {
        if (!std::isfinite(map.thickness[k]) || (has_filled && map.filled[k])) continue;
        map.sigma[k] = static_cast<float>(std::sqrt(HitVariance(inner[k], report.inner_noise) +
                                                    HitVariance(outer[k], report.outer_noise)));
        values.push_back(map.sigma[k]);
    }
    report.pixels = values.size();
    report.median_sigma = Median(values);
    return report;
}

}  // namespace pipewall
