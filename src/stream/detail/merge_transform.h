#pragma once

#include <Eigen/Core>

#include "pipewall/stream/frame_codec.h"

namespace pipewall::detail {

/// Writes pose · p of the frame's finite points to `out`, in pixel order (room for
/// `decoded.valid_points`). Depth-coded frames are back-projected and moved in one pass:
/// p = z·ray with ray = ((u - cx)/fx, (v - cy)/fy, 1) as in BackProject, and
/// pose · p = z·(R·ray) + t where R·ray is a row term plus a column term. The merger and a
/// subscriber of its republished instants build the same cloud with it.
void WriteTransformed(const DecodedFrame& decoded, Eigen::Vector3f* out);

}  // namespace pipewall::detail
