#pragma once
// Live depth cameras: frames as the device takes them, for `stream send --source kinect`.
#include <cstdint>
#include <memory>

#include "pipewall/stream/frame.h"

namespace pipewall {

/// A depth camera that delivers frames at its own pace (a live device, or a driver's playback of
/// a recording of one).
class DepthCamera {
   public:
    virtual ~DepthCamera() = default;
    /// Waits for the camera's next frame: its depth image (mm, 0 = no measurement) and capture
    /// time (ns since the Unix epoch, system clock, when the driver handed it over). False when
    /// the camera has no more frames. Throws IoError when the device fails or stays silent.
    virtual bool Next(DepthImage& depth, std::int64_t& capture_ns) = 0;
    /// Intrinsics of its depth images.
    virtual CameraIntrinsics intrinsics() const = 0;
};

/// A Kinect v1 (Xbox 360) depth camera through libfreenect.
struct KinectParams {
    int device = 0;  ///< index among the connected Kinects (>= 0)
    /// Depth camera intrinsics; the default is Nicolas Burrus's published calibration of a
    /// Kinect v1 depth camera (640 × 480), to be replaced by the device's own when known.
    CameraIntrinsics intrinsics{594.214, 591.041, 339.308, 242.739};
    double timeout_s = 2.0;  ///< a silence this long is an error (> 0)

    /// Throws ConfigError `stream.kinect: ...`.
    void Validate() const;
};

/// A Kinect v1's 11-bit raw disparity in mm: 123.6 · tan(raw / 2842.5 + 1.1863) (Stéphane
/// Magnenat's fit, OpenKinect wiki), rounded; 0 for 2047 (no measurement) and for disparities
/// past the fit's pole (about 1093) or beyond 16 bits.
std::uint16_t KinectDisparityToMm(std::uint16_t raw);

/// True when this pipewall was built with libfreenect (CMake option PIPEWALL_WITH_FREENECT).
bool KinectAvailable();

/// Opens Kinect `params.device` and starts its depth stream (640 × 480, 11-bit disparity, about
/// 30 fps), converted to mm by KinectDisparityToMm. libfreenect's `fakenect` playback of a
/// recording stands in for a device when its library comes first on LD_LIBRARY_PATH and
/// FAKENECT_PATH names the recording. Throws ConfigError when built without libfreenect or on
/// invalid params, IoError when the Kinect is not there or does not start.
std::unique_ptr<DepthCamera> OpenKinect(const KinectParams& params);

}  // namespace pipewall
