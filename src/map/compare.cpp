#include "pipewall/map/compare.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "core/format.h"
#include "json/report_json.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

// Full precision: grids that differ only in the last digits of x_start must not print alike.
std::string Describe(const MapGrid& grid) {
    return "x_start=" + detail::FormatNumber(grid.x_start, 17) +
           " dx=" + detail::FormatNumber(grid.dx, 17) + " n_x=" + std::to_string(grid.n_x) +
           " n_theta=" + std::to_string(grid.n_theta);
}

void CheckUsable(const ThicknessMap& map, const char* name) {
    if (map.grid.n_x < 1 || map.grid.n_theta < 1 || map.thickness.empty()) {
        throw InputError(std::string("compare: map ") + name + " is empty, got grid " +
                         Describe(map.grid));
    }
    if (map.thickness.size() != map.grid.size()) {
        throw InputError(std::string("compare: map ") + name +
                         " must have n_x * n_theta = " + std::to_string(map.grid.size()) +
                         " thickness values, got " + std::to_string(map.thickness.size()));
    }
    for (const auto* mask : {&map.filled, &map.hole_mask}) {
        if (!mask->empty() && mask->size() != map.grid.size()) {
            throw InputError(std::string("compare: map ") + name +
                             " has a mask layer of the wrong size, got " +
                             std::to_string(mask->size()));
        }
    }
}

// Nearest-rank percentile (the smallest value with at least p·n values at or below it).
double Percentile(std::vector<double>& values, double p) {
    const std::size_t rank = static_cast<std::size_t>(std::ceil(p * values.size()));
    const auto nth =
        values.begin() + static_cast<std::ptrdiff_t>(std::max<std::size_t>(rank, 1) - 1);
    std::nth_element(values.begin(), nth, values.end());
    return *nth;
}

}  // namespace

MapComparison CompareMaps(const ThicknessMap& a, const ThicknessMap& b) {
    CheckUsable(a, "A");
    CheckUsable(b, "B");
    if (a.grid != b.grid) {
        throw InputError("compare: grids differ, A has " + Describe(a.grid) + ", got B with " +
                         Describe(b.grid));
    }
    const std::size_t n = a.grid.size();
    MapComparison result;
    result.difference.grid = a.grid;
    result.difference.thickness.assign(n, std::numeric_limits<float>::quiet_NaN());
    // Filled pixels of either input stay recognisable in the difference picture.
    if (!a.filled.empty() || !b.filled.empty()) {
        result.difference.filled.assign(n, 0);
        for (std::size_t p = 0; p < n; ++p) {
            result.difference.filled[p] =
                (!a.filled.empty() && a.filled[p]) || (!b.filled.empty() && b.filled[p]);
        }
    }
    result.difference.metadata["units"] = "mm";
    result.difference.metadata["content"] = "difference B - A";

    CompareStats& s = result.stats;
    s.pixels = n;
    std::size_t finite_a = 0;
    std::size_t finite_b = 0;
    double sum = 0.0;
    double sum_sq = 0.0;
    std::vector<double> abs_diff;
    std::vector<double> sigmas;
    std::size_t within_3_sigma = 0;
    const bool has_sigma = b.sigma.size() == n;
    for (std::size_t p = 0; p < n; ++p) {
        const bool has_a = std::isfinite(a.thickness[p]);
        const bool has_b = std::isfinite(b.thickness[p]);
        const bool in_a_hole = !a.hole_mask.empty() && a.hole_mask[p];
        finite_a += has_a;
        finite_b += has_b;
        if (has_a && !has_b && !in_a_hole) ++s.missing_in_b;
        if (has_b && !has_a) ++s.missing_in_a;
        if (has_b && in_a_hole) ++s.b_finite_in_a_holes;
        if (!has_a || !has_b) continue;
        const double d = static_cast<double>(b.thickness[p]) - a.thickness[p];
        result.difference.thickness[p] = static_cast<float>(d);
        sum += d;
        sum_sq += d * d;
        abs_diff.push_back(std::abs(d));
        if (has_sigma && std::isfinite(b.sigma[p])) {
            sigmas.push_back(b.sigma[p]);
            within_3_sigma += std::abs(d) <= 3.0 * b.sigma[p];
        }
    }
    s.coverage_a = static_cast<double>(finite_a) / n;
    s.coverage_b = static_cast<double>(finite_b) / n;
    s.coverage_both = static_cast<double>(abs_diff.size()) / n;
    if (abs_diff.empty()) {
        // No overlap: "no error" would be a lie, so the error figures are undefined.
        const double nan = std::numeric_limits<double>::quiet_NaN();
        s.rmse = s.bias = s.mean_abs = s.p95_abs = s.p99_abs = s.max_abs = nan;
        return result;
    }
    const double m = static_cast<double>(abs_diff.size());
    s.rmse = std::sqrt(sum_sq / m);
    s.bias = sum / m;
    double abs_sum = 0.0;
    for (const double v : abs_diff) abs_sum += v;
    s.mean_abs = abs_sum / m;
    s.max_abs = *std::max_element(abs_diff.begin(), abs_diff.end());
    s.p95_abs = Percentile(abs_diff, 0.95);
    s.p99_abs = Percentile(abs_diff, 0.99);
    s.sigma_pixels = sigmas.size();
    if (!sigmas.empty()) {
        s.within_3_sigma = static_cast<double>(within_3_sigma) / sigmas.size();
        s.median_sigma = Percentile(sigmas, 0.5);
    }
    return result;
}

PointTruthStats ComparePointsToTruth(const ThicknessMap& truth, const PointCloud& points) {
    CheckUsable(truth, "truth");
    const std::size_t n = truth.grid.size();
    if (truth.inner_radius.size() != n || truth.outer_radius.size() != n) {
        throw InputError("compare: the truth map needs inner_radius and outer_radius layers of " +
                         std::to_string(n) + " pixels, got " +
                         std::to_string(truth.inner_radius.size()) + " and " +
                         std::to_string(truth.outer_radius.size()));
    }
    const bool holes = truth.hole_mask.size() == n;
    const auto sample = [](const std::vector<float>& layer, const BilinearTaps& taps) {
        double value = 0.0;
        for (int t = 0; t < 4; ++t) {
            if (taps.weight[t] != 0.0) value += taps.weight[t] * layer[taps.index[t]];
        }
        return value;  // NaN when a counted tap is
    };
    PointTruthStats s;
    std::vector<double> abs_residual;
    double sum = 0.0, sum_sq = 0.0;
    for (std::size_t k = 0; k < points.size(); ++k) {
        const Eigen::Vector3d p = points.points[k].cast<double>();
        if (!p.allFinite()) {
            throw InputError("compare: point " + std::to_string(k) + " is not finite");
        }
        BilinearTaps taps;
        if (!BilinearTapsAt(truth.grid, p.x(), std::atan2(p.z(), p.y()), taps)) {
            ++s.outside;
            continue;
        }
        const double inner = sample(truth.inner_radius, taps);
        const double outer = sample(truth.outer_radius, taps);
        if (!std::isfinite(inner) || !std::isfinite(outer)) {
            ++s.outside;
            continue;
        }
        const double r = std::hypot(p.y(), p.z());
        const bool nearer_inner = std::abs(r - inner) < std::abs(r - outer);
        const double residual = r - (nearer_inner ? inner : outer);
        s.inner += nearer_inner;
        for (int t = 0; t < 4 && holes; ++t) {
            if (taps.weight[t] != 0.0 && truth.hole_mask[taps.index[t]]) {
                ++s.in_holes;
                break;
            }
        }
        sum += residual;
        sum_sq += residual * residual;
        abs_residual.push_back(std::abs(residual));
    }
    s.points = abs_residual.size();
    if (abs_residual.empty()) {
        s.rmse = s.bias = s.p99_abs = s.max_abs = std::numeric_limits<double>::quiet_NaN();
        return s;
    }
    const double m = static_cast<double>(s.points);
    s.rmse = std::sqrt(sum_sq / m);
    s.bias = sum / m;
    s.max_abs = *std::max_element(abs_residual.begin(), abs_residual.end());
    s.p99_abs = Percentile(abs_residual, 0.99);
    return s;
}

std::string FormatPointTruthStatsJson(const PointTruthStats& stats) {
    return nlohmann::json({{"points", stats.points},
                           {"inner", stats.inner},
                           {"outside", stats.outside},
                           {"in_holes", stats.in_holes},
                           {"rmse", stats.rmse},
                           {"bias", stats.bias},
                           {"p99_abs", stats.p99_abs},
                           {"max_abs", stats.max_abs}})
        .dump();
}

double DifferenceColourRange(const CompareStats& stats) {
    return stats.p99_abs > 0.0 ? stats.p99_abs : stats.max_abs;
}

std::string FormatCompareStatsJson(const CompareStats& stats) {
    return detail::CompareStatsToJson(stats).dump();
}

std::string FormatMapGridJson(const MapGrid& grid) { return detail::MapGridToJson(grid).dump(); }

}  // namespace pipewall
