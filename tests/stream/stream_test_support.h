#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipewall/stream/frame.h"

namespace pipewall::test {

/// The real Kinect frames of PIPEWALL_REAL_DATA_DIR/pcl-kinect-frames.
inline std::string KinectDir() { return std::string(PIPEWALL_REAL_DATA_DIR) + "/pcl-kinect-frames"; }
inline std::string KinectPcd() { return KinectDir() + "/frame_20121214T142255.814212.pcd"; }
inline std::string KinectDepth() { return KinectDir() + "/frame_20121214T142255.814212_depth.tiff"; }
inline std::string MilkPcd() { return KinectDir() + "/milk_cartoon_all_small_clorox.pcd"; }

/// Indices, among the finite points of `input` in pixel order, of the pixels still finite in
/// `output` (an organized filter result): comparable with FilterResult::kept_indices.
inline std::vector<std::uint32_t> KeptCompactIndices(const Frame& input, const Frame& output) {
    std::vector<std::uint32_t> kept;
    std::uint32_t compact = 0;
    for (std::size_t i = 0; i < input.points.size(); ++i) {
        if (!input.points[i].allFinite()) continue;
        if (output.points[i].allFinite()) kept.push_back(compact);
        ++compact;
    }
    return kept;
}

}  // namespace pipewall::test
