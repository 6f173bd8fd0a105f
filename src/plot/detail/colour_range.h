#pragma once

#include <limits>
#include <string>
#include <vector>

namespace pipewall::detail {

/// `value` with 15 significant digits, for error messages ("got 0.1").
std::string FormatPlotNumber(double value);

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
