#pragma once

#include <array>
#include <cstdint>

namespace pipewall::detail {

using Rgb = std::array<std::uint8_t, 3>;

/// Grey for no-data pixels: viridis and the diverging map below never produce a neutral mid-grey
/// (viridis is never grey, the diverging map is grey only near white at its centre).
constexpr Rgb kNoDataGrey{0x80, 0x80, 0x80};

/// Sequential viridis (van der Walt & Smith, matplotlib), t in [0, 1] (clamped).
Rgb Viridis(double t);

/// Diverging blue-white-red map, t in [0, 1] (clamped), white at 0.5.
Rgb Diverging(double t);

}  // namespace pipewall::detail
