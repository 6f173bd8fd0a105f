#include "pipewall/stream/depth_camera.h"

#include <cmath>
#include <sstream>

#include "pipewall/error.h"

namespace pipewall {

void KinectParams::Validate() const {
    if (device < 0) {
        throw ConfigError("stream.kinect: device must be >= 0, got " + std::to_string(device));
    }
    if (!(timeout_s > 0.0) || !std::isfinite(timeout_s)) {
        std::ostringstream message;
        message << "stream.kinect: timeout_s must be > 0, got " << timeout_s;
        throw ConfigError(message.str());
    }
    intrinsics.Validate();
}

std::uint16_t KinectDisparityToMm(std::uint16_t raw) {
    constexpr std::uint16_t kNoMeasurement = 2047;
    if (raw >= kNoMeasurement) return 0;
    const double angle = raw / 2842.5 + 1.1863;
    if (angle >= M_PI / 2) return 0;
    const double mm = std::round(123.6 * std::tan(angle));
    return mm <= 65535.0 ? static_cast<std::uint16_t>(mm) : 0;
}

bool KinectAvailable() { return PIPEWALL_WITH_FREENECT != 0; }

#if !PIPEWALL_WITH_FREENECT
std::unique_ptr<DepthCamera> OpenKinect(const KinectParams& params) {
    params.Validate();
    throw ConfigError(
        "stream.kinect: this pipewall was built without libfreenect; configure it with "
        "-DPIPEWALL_WITH_FREENECT=ON (Debian package libfreenect-dev)");
}
#endif

}  // namespace pipewall
