#pragma once

#include <cstddef>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of MaskUncoveredPixels. The RIMLS surface runs about one support radius past the data
/// and bridges holes up to ≈ 2.5 point spacings (RIMLS.md §3.6), so a ray can hit wall that was
/// never scanned; a hit counts as covered only when a scan point of the same wall lies within
/// `max_distance` of it.
struct CoverageParams {
    /// Coverage radius, mm, >= 0; 0 = `spacing_multiple` × `point_spacing`.
    double max_distance = 0.0;
    /// Mean point spacing of the scan, mm, >= 0 (the point resolution the filters measured, or the
    /// RIMLS field's mean spacing); needed only when `max_distance` is 0.
    double point_spacing = 0.0;
    /// Coverage radius in point spacings when derived, > 0. 2 keeps every hit on a sampled wall
    /// (the farthest a surface point gets from its nearest sample is ≈ 0.7 spacings on a regular
    /// sampling, a little more with noise) and masks holes and overshoot beyond 2 spacings.
    double spacing_multiple = 2.0;

    /// The radius used: `max_distance`, or `spacing_multiple` × `point_spacing`.
    double Radius() const { return max_distance > 0.0 ? max_distance : spacing_multiple * point_spacing; }

    /// Throws ConfigError (`recon.coverage: <what>, got <value>`) when out of range or when
    /// neither `max_distance` nor `point_spacing` is positive.
    void Validate() const;
};

/// What MaskUncoveredPixels did.
struct CoverageMaskReport {
    /// Coverage radius used, mm.
    double max_distance = 0.0;
    /// Measured pixels examined (finite thickness, not hole-filled).
    std::size_t checked = 0;
    /// Pixels set to no data, and how many of them failed the inner / outer test (a pixel can fail
    /// both; a non-finite radius fails its test).
    std::size_t masked = 0;
    std::size_t inner_uncovered = 0;
    std::size_t outer_uncovered = 0;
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
