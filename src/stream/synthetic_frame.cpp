#include "pipewall/stream/synthetic_frame.h"

#include <cmath>
#include <random>
#include <sstream>

#include "pipewall/error.h"

namespace pipewall {

namespace {

// Half the length of the pipe section along the camera x axis, mm.
constexpr double kPipeHalfLength = 900.0;

}  // namespace

void SyntheticFrameParams::Validate() const {
    const auto fail = [](const char* what, double value) {
        std::ostringstream message;
        message << "stream.synthetic: " << what << ", got " << value;
        throw ConfigError(message.str());
    };
    if (width <= 0) fail("width must be > 0", width);
    if (height <= 0) fail("height must be > 0", height);
    intrinsics.Validate();
    if (!(pipe_radius > 0.0)) fail("pipe_radius must be > 0", pipe_radius);
    if (!(pipe_distance > pipe_radius)) fail("pipe_distance must be > pipe_radius", pipe_distance);
    if (!(wall_distance > pipe_distance)) {
        fail("wall_distance must be > pipe_distance", wall_distance);
    }
    if (!(noise_coefficient >= 0.0)) fail("noise_coefficient must be >= 0", noise_coefficient);
    if (!(dropout_fraction >= 0.0 && dropout_fraction < 1.0)) {
        fail("dropout_fraction must be in [0, 1)", dropout_fraction);
    }
    if (!(outlier_fraction >= 0.0 && outlier_fraction < 1.0)) {
        fail("outlier_fraction must be in [0, 1)", outlier_fraction);
    }
    if (!(max_range > 0.0 && max_range < 65535.0)) fail("max_range must be in (0, 65535)", max_range);
}

double SyntheticTrueDepth(const SyntheticFrameParams& params, double u, double v) {
    // The ray through (u, v) is t·(a, b, 1): its parameter t is the depth.
    const double a = (u - params.intrinsics.cx) / params.intrinsics.fx;
    const double b = (v - params.intrinsics.cy) / params.intrinsics.fy;
    double depth = params.wall_distance;
    if (b > 0.0) depth = std::min(depth, params.floor_height / b);
    // Pipe: y² + (z - D)² = R² with y = t·b, z = t.
    const double d = params.pipe_distance, r = params.pipe_radius;
    const double q = b * b + 1.0;
    const double discriminant = d * d - q * (d * d - r * r);
    if (discriminant >= 0.0) {
        const double t = (d - std::sqrt(discriminant)) / q;
        if (t > 0.0 && std::abs(t * a) <= kPipeHalfLength) depth = std::min(depth, t);
    }
    return depth <= params.max_range ? depth : 0.0;
}

DepthImage MakeSyntheticDepth(const SyntheticFrameParams& params) {
    params.Validate();
    DepthImage image;
    image.width = params.width;
    image.height = params.height;
    image.depth_mm.resize(std::size_t(params.width) * params.height);
    std::mt19937 random(params.seed);
    std::normal_distribution<double> gaussian(0.0, 1.0);
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    for (int v = 0; v < params.height; ++v) {
        for (int u = 0; u < params.width; ++u) {
            double z = SyntheticTrueDepth(params, u, v);
            const double draw = uniform(random);
            if (draw < params.dropout_fraction) {
                z = 0.0;
            } else if (draw < params.dropout_fraction + params.outlier_fraction && z > 0.0) {
                z = 400.0 + uniform(random) * (params.max_range - 400.0);
            } else if (z > 0.0) {
                z += params.noise_coefficient * z * z * gaussian(random);
            }
            const long rounded = std::lround(z);
            image.depth_mm[std::size_t(v) * params.width + u] =
                rounded > 0 && rounded <= params.max_range ? static_cast<std::uint16_t>(rounded) : 0;
        }
    }
    return image;
}

Frame MakeSyntheticFrame(const SyntheticFrameParams& params) {
    return BackProject(MakeSyntheticDepth(params), params.intrinsics);
}

}  // namespace pipewall
