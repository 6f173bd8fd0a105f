#pragma once

#include <string>

namespace pipewall {

/// The share of the machine's physical memory a run may plan for when no limit is given.
inline constexpr double kDefaultMemoryShare = 0.8;

/// The memory a run may plan for, bytes: `memory_gib` GiB (> 0), or kDefaultMemoryShare of the
/// machine's physical memory when `memory_gib` is NaN (`limits.memory_gib`: null). Stages that
/// would need more by their estimate refuse before allocating (ConfigError or IoError naming the
/// estimate and this limit).
double MemoryLimitBytes(double memory_gib);

/// `bytes` as GiB with three significant digits, e.g. "18.6 GiB".
std::string FormatGib(double bytes);

}  // namespace pipewall
