#pragma once
/// Kinect v1 recordings for libfreenect's fakenect playback (tests of `stream send --kinect`).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <vector>

#include "pipewall/stream/frame.h"
#include "stream/stream_test_support.h"

namespace pipewall::test {

/// The disparity a Kinect v1 reports for `mm`: the inverse of Magnenat's fit; 2047 = none.
inline std::uint16_t DisparityOf(std::uint16_t mm) {
    if (mm == 0) return 2047;
    const double raw = std::round(2842.5 * (std::atan(mm / 123.6) - 1.1863));
    return static_cast<std::uint16_t>(std::clamp(raw, 0.0, 2046.0));
}

/// Depth change of one disparity step at `mm`: d(123.6 tan a)/d(raw) = (123.6² + mm²) / (123.6 ·
/// 2842.5).
inline double DisparityStepMm(double mm) { return (123.6 * 123.6 + mm * mm) / (123.6 * 2842.5); }

/// A recording in libfreenect's `record` format: INDEX.txt lists one file per frame, named
/// d-<seconds>-<device ticks>-..., each a one-line PGM header and the frame's 640 × 480 raw
/// disparities as the device delivers them (native byte order).
inline void WriteKinectRecording(const std::filesystem::path& dir,
                                 const std::vector<DepthImage>& depths, double fps) {
    std::filesystem::create_directories(dir);
    std::ofstream index(dir / "INDEX.txt");
    for (std::size_t k = 0; k < depths.size(); ++k) {
        std::ostringstream name;
        name << "d-" << std::fixed << std::setprecision(6) << 1000.0 + double(k) / fps << "-"
             << 1000 * k << "-depth.pgm";
        std::vector<std::uint16_t> raw(depths[k].depth_mm.size());
        for (std::size_t i = 0; i < raw.size(); ++i) raw[i] = DisparityOf(depths[k].depth_mm[i]);
        std::ofstream file(dir / name.str(), std::ios::binary);
        file << "P5 640 480 65535\n";
        file.write(reinterpret_cast<const char*>(raw.data()), std::streamsize(raw.size() * 2));
        index << name.str() << "\n";
    }
}

/// The real Kinect frame of the tests, copy k 10·k mm farther so that frames tell apart.
inline std::vector<DepthImage> KinectRecordingDepths(std::size_t count) {
    const DepthImage real = ReadDepthImage(KinectDepth());
    std::vector<DepthImage> depths(count, real);
    for (std::size_t k = 0; k < count; ++k) {
        for (auto& d : depths[k].depth_mm) d = d ? std::uint16_t(d + 10 * k) : 0;
    }
    return depths;
}

}  // namespace pipewall::test
