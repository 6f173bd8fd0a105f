#pragma once

#include "pipewall/stream/frame.h"

namespace pipewall {

/// The pixels of even column and even row of a depth image, (width + 1) / 2 × (height + 1) / 2:
/// a sender that fell behind sends this (BehindPolicy::kCatchUpReduced).
DepthImage HalveDepthImage(const DepthImage& depth);

/// The intrinsics of a halved image: its pixel u' is pixel 2u' of the full one, so
/// (u' − cx/2) / (fx/2) = (2u' − cx) / fx, and a halved depth back-projects to exactly the
/// points of the full frame's kept pixels.
CameraIntrinsics HalveIntrinsics(const CameraIntrinsics& intrinsics);

/// An organized frame's pixels of even column and row with HalveIntrinsics; an unorganized
/// frame's every other point. Header fields are kept.
Frame HalveFrame(const Frame& frame);

}  // namespace pipewall
