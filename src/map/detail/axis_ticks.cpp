#include "map/detail/axis_ticks.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace pipewall::detail {

std::vector<double> LinearTicks(double lo, double hi, int min_count, double& step) {
    std::vector<double> ticks;
    step = 1.0;
    if (!(hi > lo)) return {lo};
    for (double decade = std::pow(10.0, std::ceil(std::log10(hi - lo))); decade > 0.0;
         decade /= 10.0) {
        for (const double m : {5.0, 2.0, 1.0}) {
            step = m * decade;
            ticks.clear();
            for (double k = std::ceil(lo / step - 1e-9); k * step <= hi + 1e-9 * step; k += 1.0) {
                // k * step, not an accumulated sum, so 0.1-steps do not drift; -0 prints as 0.
                ticks.push_back(k == 0.0 ? 0.0 : k * step);
            }
            if (static_cast<int>(ticks.size()) >= min_count) return ticks;
        }
    }
    return ticks;
}

std::string FormatLinearTick(double value, double step) {
    if (value == 0.0) return "0";  // not "0k" or "0.0M"
    const double magnitude = std::max(std::abs(value), std::abs(step));
    const char* suffix = "";
    double scale = 1.0;
    if (magnitude >= 1e9) {
        suffix = "G";
        scale = 1e9;
    } else if (magnitude >= 1e6) {
        suffix = "M";
        scale = 1e6;
    } else if (magnitude >= 1e4) {
        suffix = "k";
        scale = 1e3;
    }
    const double scaled_step = step / scale;
    const int decimals = std::max(0, static_cast<int>(std::ceil(-std::log10(scaled_step) - 1e-9)));
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*f%s", decimals, value / scale, suffix);
    return buffer;
}

std::string FormatDecade(int exponent) {
    static const char* kLarge[] = {"1",    "10", "100", "1k",   "10k",
                                   "100k", "1M", "10M", "100M", "1G"};
    if (exponent >= 0 && exponent <= 9) return kLarge[exponent];
    if (exponent == -1) return "0.1";
    if (exponent == -2) return "0.01";
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, "1e%d", exponent);
    return buffer;
}

}  // namespace pipewall::detail
