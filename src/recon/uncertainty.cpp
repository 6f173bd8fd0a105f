#include "pipewall/recon/uncertainty.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>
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

// One wall's points sorted along the pipe axis, with what a map row needs to place each of them.
struct AxialPoint {
    float x, y, z;
    float offset;   // radial offset from the surface, mm
    double column;  // θ / dθ, θ = atan2(z, y) in [−π, π]
    double inv_4r;  // 1 / (4 r), r its radius shrunk by a margin for rounding; inf at r = 0
};

// Adds one point's kernel weight w = (1 − d²/ρ²)⁴ to the sums of columns [begin, end) of a row,
// whose hits are at (x, hy, hz); 0 beyond the support, exact zeros. The columns are independent,
// so this vectorises without reordering any column's sums (__restrict: the arrays do not overlap).
void AddToColumns(int begin, int end, double dx2, double py, double pz, double e,
                  double inv_support2, const double* __restrict hy, const double* __restrict hz,
                  double* __restrict sw, double* __restrict sw2, double* __restrict swe,
                  double* __restrict swe2) {
    for (int j = begin; j < end; ++j) {
        const double dy = py - hy[j], dz = pz - hz[j];
        const double t = 1.0 - (dx2 + dy * dy + dz * dz) * inv_support2;
        // max(t, 0) exactly, without the comparison that would keep the loop scalar (it may
        // trap, so GCC does not if-convert it).
        const double u = 0.5 * (t + std::fabs(t));
        const double w = (u * u) * (u * u);
        sw[j] += w;
        sw2[j] += w * w;
        swe[j] += w * e;
        swe2[j] += w * e * e;
    }
}

// The wall's points with their offsets, sorted along the axis (ties by y and z: points at one
// place add alike), so that each column's sums add them in a fixed order; a point off the map
// has no offset and counts for no hit.
std::vector<AxialPoint> AxialPoints(const MapGrid& g, const std::vector<float>& radius,
                                    const PointCloud& cloud) {
    std::vector<AxialPoint> points(cloud.points.size());
    tbb::parallel_for(std::size_t{0}, cloud.points.size(), [&](std::size_t q) {
        const Eigen::Vector3f& p = cloud.points[q];
        points[q] = {p.x(), p.y(), p.z(), 0.0f, 0.0, 0.0};
    });
    tbb::parallel_sort(points.begin(), points.end(), [](const AxialPoint& a, const AxialPoint& b) {
        if (a.x != b.x) return a.x < b.x;
        return a.y < b.y || (a.y == b.y && a.z < b.z);
    });
    // Each point's radial offset from the surface, once: every hit within a support reuses it.
    // In axial order the radius layer is read a few rows at a time, not all over.
    const double inv_dtheta = 1.0 / g.dtheta();
    tbb::parallel_for(std::size_t{0}, points.size(), [&](std::size_t q) {
        AxialPoint& p = points[q];
        const double theta = std::atan2(double{p.z}, double{p.y});
        const double r = std::hypot(double{p.y}, double{p.z});
        p.offset = static_cast<float>(r - SurfaceRadius(g, radius, p.x, theta));
        p.column = theta * inv_dtheta;
        p.inv_4r = 0.25 / (r * (1.0 - 1e-6));
    });
    points.erase(std::remove_if(points.begin(), points.end(),
                                [](const AxialPoint& p) { return !std::isfinite(p.offset); }),
                 points.end());
    return points;
}

// The columns [j0, j1] (inclusive, j1 past n - 1 when the run wraps) a point can reach within
// the support of a row's hits at radius >= r_row, `chord2` = support² − dx² > 0. A point at
// radius r lies |Δθ| <= 2·asin(√s) from such a hit, s = chord2 / (4·r·r_row), and
// asin(√s) <= √(s / (1 − s)); s < 1/4 keeps the reach under a half turn, else every column.
std::pair<int, int> ColumnsReached(const AxialPoint& p, double chord2, double inv_r_row,
                                   double inv_dtheta, int n) {
    const double sin2 = chord2 * p.inv_4r * inv_r_row;
    if (!(sin2 < 0.25)) return {0, n - 1};
    const double reach = 2.0 * std::sqrt(sin2 / (1.0 - sin2)) * inv_dtheta * (1.0 + 1e-6) + 1e-3;
    // Shifted by n to be positive, so that truncation floors.
    int j0 = static_cast<int>(p.column - reach + n);
    int j1 = static_cast<int>(p.column + reach + n);
    if (j1 - j0 >= n - 1) return {0, n - 1};  // every column (a grid of very few): each once
    if (j0 >= n) {
        j0 -= n;
        j1 -= n;
    }
    return {j0, j1};
}

// One map row's hits (y, z), which of them are measured, and each column's sums Σw, Σw², Σwe,
// Σwe², for one thread to reuse row after row.
class RowSums {
   public:
    explicit RowSums(int n)
        : n_(n), hit_y_(n), hit_z_(n), sums_(4 * static_cast<std::size_t>(n)), measured_(n) {}

    // Loads row i's hits and clears the sums; returns the smallest measured hit radius (inf
    // when none is measured).
    double Load(const ThicknessMap& map, const std::vector<float>& radius, int i,
                const std::vector<double>& cos_theta, const std::vector<double>& sin_theta) {
        const bool has_filled = map.filled.size() == map.grid.size();
        double r_row = std::numeric_limits<double>::infinity();
        for (int j = 0; j < n_; ++j) {
            const std::size_t k = map.grid.Index(i, j);
            const double r = radius[k];
            measured_[j] = std::isfinite(map.thickness[k]) && !(has_filled && map.filled[k]) &&
                           std::isfinite(r);
            // An unmeasured column's sums are not read; its hit only needs to be finite.
            hit_y_[j] = measured_[j] ? r * cos_theta[j] : 0.0;
            hit_z_[j] = measured_[j] ? r * sin_theta[j] : 0.0;
            if (measured_[j]) r_row = std::min(r_row, r);
        }
        std::fill(sums_.begin(), sums_.end(), 0.0);
        return r_row;
    }

    // Adds the point to columns [j0, j1] (wrapping past n - 1), dx2 its squared axial distance.
    void Add(const AxialPoint& p, double dx2, double inv_support2, std::pair<int, int> columns) {
        const auto [j0, j1] = columns;
        double* sw = sums_.data();
        const auto add = [&](int begin, int end) {
            AddToColumns(begin, end, dx2, p.y, p.z, p.offset, inv_support2, hit_y_.data(),
                         hit_z_.data(), sw, sw + n_, sw + 2 * n_, sw + 3 * n_);
        };
        if (j1 < n_) {
            add(j0, j1 + 1);
        } else {
            add(j0, n_);
            add(0, j1 - n_ + 1);
        }
    }

    // The statistics of row i's measured hits that have a point in their support.
    void Store(const MapGrid& g, int i, std::vector<HitStats>& stats) const {
        const double *sw = sums_.data(), *sw2 = sw + n_, *swe = sw + 2 * n_, *swe2 = sw + 3 * n_;
        for (int j = 0; j < n_; ++j) {
            if (!measured_[j] || !(sw[j] > 0.0)) continue;
            HitStats& h = stats[g.Index(i, j)];
            h.count = static_cast<float>(sw[j] * sw[j] / sw2[j]);
            h.offset = static_cast<float>(swe[j] / sw[j]);
            if (h.count >= kMinCountForScatter) {
                // Bessel's correction for the effective count.
                const double mean = swe[j] / sw[j];
                const double var = std::max(0.0, swe2[j] / sw[j] - mean * mean);
                h.scatter = static_cast<float>(std::sqrt(var * h.count / (h.count - 1.0)));
            }
        }
    }

   private:
    int n_;
    std::vector<double> hit_y_, hit_z_, sums_;
    std::vector<char> measured_;
};

// The statistics of every measured pixel's hit on one wall. Each map row gathers the points
// within the support of its axial position; each point then adds its weight to the row's
// columns within the support's angular reach at its radius and axial distance, a contiguous
// run that vectorises across columns (each column's sums still add the points one at a time in
// axial order, so the result does not depend on the threads). Cubic grid cells around each hit
// had tested three times as many points as lay in the support, one at a time.
std::vector<HitStats> WallHitStats(const ThicknessMap& map, const std::vector<float>& radius,
                                   const PointCloud& cloud, double support, const char* wall) {
    detail::CheckWallPointsFinite(cloud, kWhere, wall);
    const MapGrid& g = map.grid;
    const int n = g.n_theta;
    const double inv_dtheta = 1.0 / g.dtheta();
    const std::vector<AxialPoint> points = AxialPoints(g, radius, cloud);
    std::vector<double> cos_theta(n), sin_theta(n);
    for (int j = 0; j < n; ++j) {
        cos_theta[j] = std::cos(g.Theta(j));
        sin_theta[j] = std::sin(g.Theta(j));
    }
    const double support2 = support * support;
    const double inv_support2 = 1.0 / support2;
    std::vector<HitStats> stats(g.size());
    tbb::parallel_for(tbb::blocked_range<int>(0, g.n_x), [&](const tbb::blocked_range<int>& rows) {
        RowSums row(n);
        for (int i = rows.begin(); i != rows.end(); ++i) {
            const double r_row = row.Load(map, radius, i, cos_theta, sin_theta);
            if (!std::isfinite(r_row)) continue;
            const double x = g.X(i);
            const double inv_r_row =
                r_row > 0.0 ? 1.0 / r_row : std::numeric_limits<double>::infinity();
            const auto first =
                std::lower_bound(points.begin(), points.end(), x - support,
                                 [](const AxialPoint& p, double v) { return p.x < v; });
            for (auto p = first; p != points.end() && p->x <= x + support; ++p) {
                const double dx = p->x - x;
                const double dx2 = dx * dx;
                const double chord2 = support2 - dx2;
                if (!(chord2 > 0.0)) continue;
                row.Add(*p, dx2, inv_support2,
                        ColumnsReached(*p, chord2, inv_r_row, inv_dtheta, n));
            }
            row.Store(g, i, stats);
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
