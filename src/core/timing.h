#pragma once

#include <chrono>

namespace pipewall::detail {

/// Seconds of wall time since `start`, for the per-stage timings of the reports.
inline double SecondsSince(std::chrono::steady_clock::time_point start) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

}  // namespace pipewall::detail
