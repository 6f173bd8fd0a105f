#pragma once

#include <cstdint>

#include "pipewall/stream/frame.h"

namespace pipewall {

/// A synthetic Kinect-like scene: a horizontal pipe section in front of a back wall on a floor,
/// seen by a 640 × 480 camera.
struct SyntheticFrameParams {
    int width = 640;                ///< columns (> 0)
    int height = 480;               ///< rows (> 0)
    CameraIntrinsics intrinsics;    ///< pinhole model of the camera
    double pipe_radius = 250.0;     ///< outer radius of the pipe, mm (> 0)
    double pipe_distance = 1500.0;  ///< depth of the pipe axis from the camera, mm (> radius)
    double wall_distance = 3000.0;  ///< depth of the back wall, mm (> pipe_distance)
    double floor_height = 600.0;    ///< floor plane y = floor_height (camera y points down), mm
    /// Depth noise sigma = noise_coefficient × z², z in mm (Kinect: 1.425e-3 z² with z in m,
    /// i.e. 1.425e-6 per mm; Khoshelham & Elberink 2012, the paper's ref. [13]).
    double noise_coefficient = 1.425e-6;
    double dropout_fraction = 0.02;  ///< fraction of pixels randomly invalid, [0, 1)
    double outlier_fraction = 0.002; ///< fraction of pixels replaced by a random depth, [0, 1)
    double max_range = 4000.0;       ///< depths beyond this are invalid (0), mm
    std::uint32_t seed = 1;          ///< seed of the std::mt19937 noise generator

    /// Throws ConfigError `stream.synthetic: ...` naming the offending field.
    void Validate() const;
};

/// The noise-free depth (mm, not quantised; 0 = nothing within max_range) of the scene at pixel
/// (u, v): the analytic truth of the synthetic frames.
double SyntheticTrueDepth(const SyntheticFrameParams& params, double u, double v);

/// A synthetic depth image: true depth plus Gaussian noise of sigma noise_coefficient z²,
/// rounded to mm, with random dropouts and outliers. Deterministic for a given seed.
DepthImage MakeSyntheticDepth(const SyntheticFrameParams& params);

/// BackProject(MakeSyntheticDepth(params), params.intrinsics).
Frame MakeSyntheticFrame(const SyntheticFrameParams& params);

}  // namespace pipewall
