#pragma once

#include "pipewall/map/thickness_map.h"

namespace pipewall {

/// `source`'s thickness resampled onto `grid` bilinearly in (x, θ), θ wrapping around: each
/// target pixel interpolates the four source pixels around it. The result is NaN where any of
/// those four is NaN or x lies outside the source rows' range [X(0), X(n_x − 1)], and its
/// `hole_mask` (when the source has one) is 1 where any of them is in a hole. Bilinear, so a
/// smooth field sampled at steps h is reproduced to O(h²); the synth truth (0.5 mm, 0.25°) is far
/// finer than the features' curvature except at the narrowest, deepest pits. Throws InputError
/// when the source thickness layer does not match its grid, ConfigError for an invalid grid.
ThicknessMap ResampleMap(const ThicknessMap& source, const MapGrid& grid);

}  // namespace pipewall
