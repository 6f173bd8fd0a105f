// A Kinect v1 through libfreenect (PIPEWALL_WITH_FREENECT).
#include <libfreenect.h>

#include <array>
#include <chrono>
#include <vector>

#include "pipewall/error.h"
#include "pipewall/stream/depth_camera.h"
#include "pipewall/stream/stream.h"

namespace pipewall {

namespace {

class KinectCamera final : public DepthCamera {
   public:
    explicit KinectCamera(const KinectParams& params) : params_(params) {
        for (std::size_t raw = 0; raw < to_mm_.size(); ++raw) {
            to_mm_[raw] = KinectDisparityToMm(static_cast<std::uint16_t>(raw));
        }
        if (freenect_init(&context_, nullptr) < 0) {
            context_ = nullptr;
            throw IoError("stream.kinect: libfreenect could not start (no USB access?)");
        }
        freenect_set_log_level(context_, FREENECT_LOG_ERROR);
        freenect_select_subdevices(context_, FREENECT_DEVICE_CAMERA);
        const int devices = freenect_num_devices(context_);
        if (params.device >= devices) {
            Close();
            throw IoError("stream.kinect: no Kinect " + std::to_string(params.device) +
                          ": libfreenect finds " + std::to_string(devices) + " connected");
        }
        if (freenect_open_device(context_, &device_, params.device) < 0) {
            device_ = nullptr;
            Close();
            throw IoError("stream.kinect: Kinect " + std::to_string(params.device) +
                          " did not open (in use, or no permission on its USB device)");
        }
        // 11-bit disparity: the one depth format every libfreenect and its playback deliver.
        const freenect_frame_mode mode =
            freenect_find_depth_mode(FREENECT_RESOLUTION_MEDIUM, FREENECT_DEPTH_11BIT);
        if (!mode.is_valid || mode.width != kWidth || mode.height != kHeight ||
            mode.bytes != kWidth * kHeight * 2) {
            Close();
            throw IoError("stream.kinect: the 640 x 480 11-bit depth mode is not available");
        }
        raw_.resize(std::size_t(kWidth) * kHeight);
        freenect_set_user(device_, this);
        freenect_set_depth_callback(device_, &KinectCamera::OnDepth);
        if (freenect_set_depth_mode(device_, mode) < 0 || freenect_start_depth(device_) < 0) {
            Close();
            throw IoError("stream.kinect: Kinect " + std::to_string(params.device) +
                          " did not start its depth stream");
        }
        streaming_ = true;
    }

    ~KinectCamera() override { Close(); }

    bool Next(DepthImage& depth, std::int64_t& capture_ns) override {
        fresh_ = false;
        const auto deadline = std::chrono::steady_clock::now() +
                              std::chrono::duration<double>(params_.timeout_s);
        while (!fresh_) {
            // Returns once libfreenect has handled what the device sent (the playback: one
            // recorded line, at its recorded time); < 0 at a device error or a playback's end.
            if (freenect_process_events(context_) < 0) return false;
            if (!fresh_ && std::chrono::steady_clock::now() > deadline) {
                throw IoError("stream.kinect: Kinect " + std::to_string(params_.device) +
                              " sent no depth frame for " + std::to_string(params_.timeout_s) +
                              " s");
            }
        }
        depth.width = kWidth;
        depth.height = kHeight;
        depth.depth_mm.resize(raw_.size());
        for (std::size_t i = 0; i < raw_.size(); ++i) depth.depth_mm[i] = to_mm_[raw_[i] & 2047];
        capture_ns = capture_ns_;
        return true;
    }

    CameraIntrinsics intrinsics() const override { return params_.intrinsics; }

   private:
    static constexpr int kWidth = 640;
    static constexpr int kHeight = 480;

    static void OnDepth(freenect_device* device, void* data, std::uint32_t /*device_ticks*/) {
        auto* self = static_cast<KinectCamera*>(freenect_get_user(device));
        // The device's own tick counter is not on any host clock: the frame is timed on arrival.
        self->capture_ns_ = NowNs();
        const auto* raw = static_cast<const std::uint16_t*>(data);
        self->raw_.assign(raw, raw + self->raw_.size());
        self->fresh_ = true;
    }

    void Close() {
        if (device_) {
            if (streaming_) freenect_stop_depth(device_);
            freenect_close_device(device_);
            device_ = nullptr;
        }
        if (context_) {
            freenect_shutdown(context_);
            context_ = nullptr;
        }
    }

    KinectParams params_;
    freenect_context* context_ = nullptr;
    freenect_device* device_ = nullptr;
    bool streaming_ = false;
    std::array<std::uint16_t, 2048> to_mm_{};
    std::vector<std::uint16_t> raw_;  ///< the latest frame's disparities
    bool fresh_ = false;              ///< raw_ came since the last Next
    std::int64_t capture_ns_ = 0;
};

}  // namespace

std::unique_ptr<DepthCamera> OpenKinect(const KinectParams& params) {
    params.Validate();
    return std::make_unique<KinectCamera>(params);
}

}  // namespace pipewall
