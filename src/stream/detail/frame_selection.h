#pragma once

// How the frame filters build their result from the frame: a selection masked back into the
// pixels, or points that replace the frame.

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/stream/organized_filters.h"
#include "stream/detail/pixel.h"

namespace pipewall::detail {

// A result with the frame's header fields and its count of finite points; InputError for a frame
// without any.
inline FrameFilterResult StartResult(const Frame& frame) {
    FrameFilterResult result;
    result.frame.camera_id = frame.camera_id;
    result.frame.sequence = frame.sequence;
    result.frame.capture_ns = frame.capture_ns;
    result.frame.intrinsics = frame.intrinsics;
    result.frame.pose = frame.pose;
    result.points_in = frame.CountValid();
    if (result.points_in == 0) {
        throw InputError("stream.filter: the frame has no finite point, got " +
                         std::to_string(frame.points.size()) + " invalid pixels");
    }
    return result;
}

// Organized output: the input with the pixels where keep(pixel) is false set to NaN. keep is
// called for the finite pixels only, in ascending order.
template <class Keep>
void MaskFrame(const Frame& frame, FrameFilterResult& result, Keep keep) {
    result.frame.width = frame.width;
    result.frame.height = frame.height;
    result.frame.organized = frame.organized;
    result.frame.points = frame.points;
    for (std::size_t i = 0; i < frame.points.size(); ++i) {
        if (!IsFinite(frame.points[i])) continue;
        if (keep(i)) {
            ++result.points_out;
        } else {
            result.frame.points[i] = Eigen::Vector3f::Constant(kNaN);
        }
    }
    if (!frame.organized) {
        auto& points = result.frame.points;
        points.erase(std::remove_if(points.begin(), points.end(),
                                    [](const Eigen::Vector3f& p) { return !IsFinite(p); }),
                     points.end());
        result.frame.width = static_cast<int>(points.size());
        result.frame.height = 1;
    }
}

// Unorganized output: `points` replace the frame's.
inline void SetUnorganized(FrameFilterResult& result, std::vector<Eigen::Vector3f> points) {
    result.frame.organized = false;
    result.frame.width = static_cast<int>(points.size());
    result.frame.height = 1;
    result.points_out = points.size();
    result.frame.points = std::move(points);
}

}  // namespace pipewall::detail
