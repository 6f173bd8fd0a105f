#pragma once

#include <cstdio>
#include <string>

namespace pipewall::detail {

/// `value` with `digits` significant digits: 15 reads well in error messages ("got 0.1"), 17
/// round-trips every double exactly (file headers).
inline std::string FormatNumber(double value, int digits = 15) {
    char buffer[40];
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
    return buffer;
}

}  // namespace pipewall::detail
