#pragma once

// A frame's pixel without a point holds NaN coordinates.

#include <Eigen/Core>
#include <limits>

namespace pipewall::detail {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

inline bool IsFinite(const Eigen::Vector3f& p) { return p.allFinite(); }

}  // namespace pipewall::detail
