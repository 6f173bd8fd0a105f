#include "pipewall/stream/reduced_frame.h"

namespace pipewall {

DepthImage HalveDepthImage(const DepthImage& depth) {
    DepthImage half;
    half.width = (depth.width + 1) / 2;
    half.height = (depth.height + 1) / 2;
    half.depth_mm.resize(std::size_t(half.width) * half.height);
    std::uint16_t* out = half.depth_mm.data();
    for (int v = 0; v < depth.height; v += 2) {
        for (int u = 0; u < depth.width; u += 2) *out++ = depth.at(u, v);
    }
    return half;
}

CameraIntrinsics HalveIntrinsics(const CameraIntrinsics& intrinsics) {
    return {intrinsics.fx / 2, intrinsics.fy / 2, intrinsics.cx / 2, intrinsics.cy / 2};
}

Frame HalveFrame(const Frame& frame) {
    Frame half = frame;
    half.points.clear();
    if (!frame.organized) {
        for (std::size_t i = 0; i < frame.points.size(); i += 2) half.points.push_back(frame.points[i]);
        half.width = static_cast<int>(half.points.size());
        return half;
    }
    half.width = (frame.width + 1) / 2;
    half.height = (frame.height + 1) / 2;
    half.intrinsics = HalveIntrinsics(frame.intrinsics);
    half.points.reserve(std::size_t(half.width) * half.height);
    for (int v = 0; v < frame.height; v += 2) {
        for (int u = 0; u < frame.width; u += 2) {
            half.points.push_back(frame.points[std::size_t(v) * frame.width + u]);
        }
    }
    return half;
}

}  // namespace pipewall
