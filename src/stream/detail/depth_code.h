#pragma once

#include <Eigen/Core>

#include <cmath>
#include <cstdint>

namespace pipewall::detail {

/// A point's 16-bit depth as ToDepthImage writes it: round(z) in mm, 0 (invalid) for a
/// non-finite point or z outside [0.5, 65535.5).
inline std::uint16_t DepthCodeOf(const Eigen::Vector3f& p) {
    const float z = p.z();
    const bool ok = p.allFinite() && z >= 0.5f && z < 65535.5f;
    return ok ? static_cast<std::uint16_t>(std::lround(z)) : 0;
}

}  // namespace pipewall::detail
