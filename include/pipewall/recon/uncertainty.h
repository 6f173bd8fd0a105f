#pragma once

#include <cstddef>
#include <limits>

#include "pipewall/map/thickness_map.h"
#include "pipewall/types.h"

namespace pipewall {

/// Settings of EstimateThicknessSigma.
struct UncertaintyParams {
    /// Radius around a wall hit whose scan points inform its σ, mm, > 0: the RIMLS support radius
    /// of that wall (filter_scale × its mean h), the neighbourhood the surface averages over.
    double inner_support_radius = 0.0;
    double outer_support_radius = 0.0;

    /// Throws ConfigError (`recon.uncertainty: <what>, got <value>`).
    void Validate() const;
};

/// What EstimateThicknessSigma found.
struct UncertaintyReport {
    /// Each wall's scan noise, mm: the median over the map of the points' local scatter about the
    /// reconstructed surface (which locally is the plane, or curve, the points were fitted with).
    double inner_noise = std::numeric_limits<double>::quiet_NaN();
    double outer_noise = std::numeric_limits<double>::quiet_NaN();
    std::size_t pixels = 0;  ///< measured pixels given a σ
    double median_sigma = std::numeric_limits<double>::quiet_NaN();
};

/// Sets `map.sigma`: one standard deviation of each measured pixel's thickness (finite, not
/// hole-filled; NaN elsewhere). Each wall's hit is an average of the scan points within the
/// support radius, weighted by the RIMLS kernel φ = (1 − d²/ρ²)⁴, so its error is the points'
/// scatter over the kernel's effective count N = (Σφ)²/Σφ², plus any offset of the points' mean
/// from the surface (a misfit the smoothing left); σ² = σ_inner² + σ_outer². A wall's scatter is
/// the larger of its local value and the wall's noise, so that a few points that happen to agree
/// do not claim more than the scanner delivers. Points are in the pipe frame (mm). Parallel and
/// deterministic. Throws ConfigError for bad params, InputError when the map lacks its radius
/// layers or a point is not finite.
UncertaintyReport EstimateThicknessSigma(ThicknessMap& map, const PointCloud& inner_points,
                                         const PointCloud& outer_points,
                                         const UncertaintyParams& params);

}  // namespace pipewall
