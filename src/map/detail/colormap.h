#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace pipewall::detail {

using Rgb = std::array<std::uint8_t, 3>;

/// Grey for no-data pixels: viridis and the diverging map below never produce a neutral mid-grey
/// (viridis is never grey, the diverging map is grey only near white at its centre).
constexpr Rgb kNoDataGrey{0x80, 0x80, 0x80};

/// Sequential viridis (van der Walt & Smith, matplotlib), t in [0, 1] (clamped).
Rgb Viridis(double t);

/// Diverging blue-white-red map, t in [0, 1] (clamped), white at 0.5.
Rgb Diverging(double t);

/// A range of values; lo > hi (the default) while it holds none.
struct ValueRange {
    double lo = std::numeric_limits<double>::infinity();
    double hi = -std::numeric_limits<double>::infinity();

    /// Widens the range to the finite entries of `values`.
    void Extend(const std::vector<float>& values);
};

/// Colour-scale range of a picture of `data`: `value_min` / `value_max` where set (not NaN), else
/// the data's (±max |value| when `diverging`, [0, 1] when `data` is empty); a constant scale is
/// widened by ±0.5 so that it stays readable. Throws ConfigError
/// "<where>: value_min must not exceed value_max, got [lo, hi]" when a bound is infinite or
/// lo > hi.
ValueRange ResolveColourRange(ValueRange data, bool diverging, double value_min, double value_max,
                              const std::string& where);

}  // namespace pipewall::detail
