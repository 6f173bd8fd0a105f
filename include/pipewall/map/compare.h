#pragma once

#include <cstddef>
#include <string>
#include <limits>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// Statistics of B − A over the pixels where both are finite. Percentiles are nearest-rank
/// (the smallest |B − A| with at least p·n values at or below it). With no pixel finite in both,
/// rmse, bias and the |B − A| figures are NaN ("no error" would be a lie).
struct CompareStats {
    std::size_t pixels = 0;
    double coverage_a = 0.0;     ///< finite fraction of A
    double coverage_b = 0.0;     ///< finite fraction of B
    double coverage_both = 0.0;  ///< fraction finite in both
    /// Pixels finite in A but not in B, and the reverse.
    std::size_t missing_in_b = 0;
    std::size_t missing_in_a = 0;
    /// Pixels inside A's hole mask where B nevertheless has a value (invented or filled wall).
    std::size_t b_finite_in_a_holes = 0;
    double rmse = 0.0;
    double bias = 0.0;  ///< mean of B − A
    double mean_abs = 0.0;
    double p95_abs = 0.0;
    double p99_abs = 0.0;
    double max_abs = 0.0;
    /// When B carries a sigma layer (a run's map against a truth A): the common pixels with a
    /// finite σ, the share of them with |B − A| <= 3σ, and their median σ (NaN without any).
    std::size_t sigma_pixels = 0;
    double within_3_sigma = std::numeric_limits<double>::quiet_NaN();
    double median_sigma = std::numeric_limits<double>::quiet_NaN();
};

/// Result of CompareMaps.
struct MapComparison {
    /// B − A, NaN where either is NaN; same grid as the inputs. Its `filled` layer is the union of
    /// the inputs' filled masks (empty when neither has one).
    ThicknessMap difference;
    CompareStats stats;
};

/// Compares the thickness layers of two maps on the same grid. When `a` carries a hole mask
/// (synth ground truth), pixels inside it are excluded from the "missing" counts of B.
/// Throws InputError when the grids differ (naming both) or a map is empty.
MapComparison CompareMaps(const ThicknessMap& a, const ThicknessMap& b);

/// Half-width of the symmetric colour scale of a B − A picture (compare's difference.png, run's
/// octree_minus_embree.png): the p99 of |B − A|, or its maximum when that is 0. A few pixels at
/// hole edges and map borders, where both maps are least sure, can differ by far more than the
/// rest; a scale stretched to them shows a tenth of a millimetre of wall loss as agreement, while
/// past ±p99 they saturate at the ends and stay visible. When over 99 % of the common pixels
/// agree exactly (B an edit of A), the maximum shows the few that differ at their size. 0 when the
/// maps agree on every common pixel and NaN without one: no range to set.
double DifferenceColourRange(const CompareStats& stats);

/// How far points lie from the walls of a truth map whose inner_radius and outer_radius layers
/// hold each wall's radius (`pipewall synth`'s truth.exr: the analytic radii, also inside holes).
/// A point's residual is its radial one, sqrt(y² + z²) − R(x, θ), with R the nearer of the two
/// walls' radii interpolated bilinearly at the point's (x, θ): on a pit's flank it is at least the
/// distance along the surface normal. Percentiles are nearest-rank; NaN without a compared point.
struct PointTruthStats {
    /// Points compared, and of them those nearer the inner wall.
    std::size_t points = 0;
    std::size_t inner = 0;
    /// Points not compared: x outside the map's rows, or a truth radius NaN around them.
    std::size_t outside = 0;
    /// Compared points on a pixel of the truth's hole mask (unscanned wall; included).
    std::size_t in_holes = 0;
    double rmse = 0.0;
    double bias = 0.0;  ///< mean residual (positive: farther from the axis than the truth)
    double p99_abs = 0.0;
    double max_abs = 0.0;
};

/// Compares `points` (pipe frame, mm) with the walls of `truth` (see PointTruthStats). Throws
/// InputError when the truth map lacks its radius layers or a point is not finite.
PointTruthStats ComparePointsToTruth(const ThicknessMap& truth, const PointCloud& points);

/// `stats` as the text of one compact JSON object with the keys points, inner, outside, in_holes,
/// rmse, bias, p99_abs and max_abs (NaN figures as null).
std::string FormatPointTruthStatsJson(const PointTruthStats& stats);

/// `stats` as the text of one compact JSON object with the keys pixels, coverage_a, coverage_b,
/// coverage_both, missing_in_a, missing_in_b, b_finite_in_a_holes, rmse, bias, mean_abs, p95_abs,
/// p99_abs, max_abs, sigma_pixels, within_3_sigma and median_sigma; NaN figures (no common pixel)
/// are null. The same object the sweep and
/// pipeline reports embed, for callers without access to the library's JSON internals.
std::string FormatCompareStatsJson(const CompareStats& stats);

/// `grid` as the text of one compact JSON object with the keys x_start, dx, n_x, n_theta and
/// dtheta_deg: the grid object the compare and sweep reports carry.
std::string FormatMapGridJson(const MapGrid& grid);

}  // namespace pipewall
