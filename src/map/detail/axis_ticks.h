#pragma once

#include <string>
#include <vector>

namespace pipewall::detail {

/// Tick positions of a linear axis over [lo, hi]: the coarsest round step (1, 2 or 5 times a power
/// of ten) giving at least `min_count` ticks inside the range. `step` receives that step.
std::vector<double> LinearTicks(double lo, double hi, int min_count, double& step);

/// Label of a linear tick with as many decimals as `step` needs; values of 10 000 and more
/// (in magnitude) use k / M / G suffixes ("250k", "1.5M") so that long counts stay short.
std::string FormatLinearTick(double value, double step);

/// Label of a power of ten 10^exponent: "1", "10", "100", "1k" ... "1G", and "0.1", "0.01",
/// "1e-3" ... below one.
std::string FormatDecade(int exponent);

}  // namespace pipewall::detail
