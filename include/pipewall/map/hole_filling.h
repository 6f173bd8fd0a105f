#pragma once

#include <cstddef>

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// Hole filling of paper §5.1.
struct HoleFillParams {
    /// Fill only NaN regions whose diameter is below this, mm (> 0). The diameter of a region is
    /// the larger of its axial and circumferential extents, the latter measured as an arc on
    /// `reference_radius`.
    double max_diameter = 10.0;
    /// Radius on which circumferential extents are measured, mm; <= 0 = the map's median outer
    /// radius (or median thickness layer's radius when absent, see ComputeHoleFill).
    double reference_radius = 0.0;
    /// Safety cap on the convolution sweeps.
    int max_iterations = 10000;

    void Validate() const;  ///< throws ConfigError naming `hole_filling.<key>`
};

struct HoleFillReport {
    std::size_t holes_total = 0;    ///< NaN regions before filling
    std::size_t holes_filled = 0;   ///< regions small enough and filled
    std::size_t pixels_filled = 0;
    int iterations = 0;
};

/// Iterative normalised convolution with [1 2 1; 2 0 2; 1 2 1] on the pixels of small holes only
/// (8-connected NaN regions, θ wraps around, rows do not): each sweep gives every hole pixel with
/// at least one known neighbour the kernel-weighted mean of its known neighbours, until the small
/// holes are full. Fills `thickness` (and the radius layers when present) and marks `filled`.
/// With a `sigma` layer, a filled hole's pixels get σ² = the mean σ² of the measured ring around
/// the hole plus the variance of the ring's thickness.
/// Rows at the map's axial ends are never wrapped.
HoleFillReport FillHoles(ThicknessMap& map, const HoleFillParams& params = {});

}  // namespace pipewall
