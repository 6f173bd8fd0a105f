#pragma once

#include <cstddef>
#include <limits>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of MaskUncoveredPixels. The RIMLS surface runs about one support radius past the data
/// and bridges holes up to ≈ 2.5 point spacings (RIMLS.md §3.6), so a ray can hit wall that was
/// never scanned; a hit counts as covered only when a scan point of the same wall lies near it.
///
/// "Near" scales with the local density when derived: scans are denser in some places than in
/// others (a hand-held scanner moving at uneven speed), and one radius for the whole scan either
/// punches false holes into the sparse parts or lets the dense parts invent wall into real holes.
/// Each scan point p covers the ball of radius `spacing_multiple` × s(p), where s(p) is the
/// distance from p to its `local_neighbors`-th nearest point of the same wall, clamped to
/// [1, `max_spacing_ratio`] × `point_spacing`.
struct CoverageParams {
    /// Fixed coverage radius for every point, mm, >= 0; 0 = derived from the spacing (above).
    double max_distance = 0.0;
    /// Mean point spacing of the scan, mm, >= 0 (the point resolution the filters measured, or the
    /// RIMLS field's mean spacing); needed only when `max_distance` is 0.
    double point_spacing = 0.0;
    /// Coverage radius in (local) point spacings when derived, > 0.
    double spacing_multiple = 2.0;
    /// Which neighbour's distance measures the local spacing, >= 1; 0 = no local scaling (every
    /// point covers `spacing_multiple` × `point_spacing`). A small count matters: at a hole's rim
    /// half of a point's neighbourhood is missing, so a far neighbour (the 6th, say) would grow
    /// the rim points' radii and let them cover the hole; the 3rd nearest lies along the rim.
    int local_neighbors = 3;
    /// Upper clamp of the local spacing in units of `point_spacing`, >= 1, so that isolated points
    /// cannot cover a large hole.
    double max_spacing_ratio = 3.0;
    /// Share of a point's coverage radius that counts where the covering points all lie on one
    /// side of the hit (a hole's rim, past which the reconstructed surface curls away from the
    /// truth), in (0, 1]; 1 = no rim rule. Elsewhere the whole radius counts, so random gaps of a
    /// sparse scan stay covered.
    double rim_share = 0.6;

    /// Uncovered pixels are masked only where they (with the map's other no-data pixels around
    /// them) form a region of at least this area, mm²; smaller gaps keep their measured value.
    /// NaN = derived: (`spacing_multiple` × `point_spacing`)², or `max_distance`², i.e. a region
    /// about the size of one point's coverage disc. 0 = mask every uncovered pixel.
    double min_masked_area = std::numeric_limits<double>::quiet_NaN();

    double MinMaskedArea() const {
        if (!std::isnan(min_masked_area)) return min_masked_area;
        const double r = max_distance > 0.0 ? max_distance : spacing_multiple * point_spacing;
        return r * r;
    }

    /// The largest radius any point covers: `max_distance`, or `spacing_multiple` ×
    /// `point_spacing` × (`max_spacing_ratio` with local scaling, else 1).
    double Radius() const {
        if (max_distance > 0.0) return max_distance;
        return spacing_multiple * point_spacing * (local_neighbors > 0 ? max_spacing_ratio : 1.0);
    }

    /// Throws ConfigError (`recon.coverage: <what>, got <value>`) when out of range or when
    /// neither `max_distance` nor `point_spacing` is positive.
    void Validate() const;
};

/// What MaskUncoveredPixels did.
struct CoverageMaskReport {
    /// Largest coverage radius of any point, mm.
    double max_distance = 0.0;
    /// Measured pixels examined (finite thickness, not hole-filled).
    std::size_t checked = 0;
    /// Pixels set to no data; and how many checked pixels failed the inner / outer test (a pixel
    /// can fail both; a non-finite radius fails its test), masked or kept.
    std::size_t masked = 0;
    std::size_t inner_uncovered = 0;
    std::size_t outer_uncovered = 0;
    /// Uncovered pixels kept because their no-data region was under `min_masked_area`.
    std::size_t kept_small_gaps = 0;
};

/// Sets thickness, inner_radius and outer_radius to NaN at every measured pixel whose inner hit
/// (x_i, r_in cos θ_j, r_in sin θ_j) has no point of `inner_points` within the coverage radius, or
/// whose outer hit has no point of `outer_points` within it. Points are in the pipe frame (mm).
/// Pixels marked in `map.filled` are left alone: run this before hole filling. Parallel and
/// deterministic. Throws ConfigError for bad params, InputError when the map lacks its radius
/// layers or a point is not finite.
CoverageMaskReport MaskUncoveredPixels(ThicknessMap& map, const PointCloud& inner_points,
                                       const PointCloud& outer_points,
                                       const CoverageParams& params);

}  // namespace pipewall
