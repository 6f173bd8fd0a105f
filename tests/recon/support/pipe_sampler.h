#pragma once

// Synthetic pipe walls with analytic truth for the recon tests: a tube along x whose radius may be
// oval and pitted, sampled on a jittered (x, arc length) lattice with radial noise.

#include <Eigen/Core>
#include <cmath>
#include <random>
#include <vector>

#include "pipewall/recon/wall_points.h"
#include "pipewall/types.h"

namespace pipewall::test {

constexpr double kPi = 3.14159265358979323846;

/// A smooth cos^2-profiled pit eating `depth` mm into one wall.
struct Pit {
    Wall wall = Wall::kOuter;
    double x = 0.0;
    double theta = 0.0;
    double radius = 8.0;  // mm, on the surface
    double depth = 4.0;   // mm
};

struct PipeSpec {
    double r_inner = 263.0;
    double r_outer = 275.0;
    double x_min = 0.0;  // the pipe spans [x_min, x_min + length]
    double length = 200.0;
    double spacing = 1.0;  // lattice step, mm
    double noise = 0.0;    // radial Gaussian sigma, mm
    double ovality = 0.0;  // r(theta) = r (1 + ovality cos 2 theta), relative to r_outer
    /// Density factor range over theta: the lattice step along the arc is spacing / factor with
    /// factor = 1 + density_variation sin(theta) (0 = uniform).
    double density_variation = 0.0;
    std::vector<Pit> pits;
    /// Hole in the outer wall: theta range and x range with no outer samples (empty if lo >= hi).
    double hole_theta_lo = 0.0, hole_theta_hi = 0.0, hole_x_lo = 0.0, hole_x_hi = 0.0;
    double outlier_fraction = 0.0;  // far (8 - 30 mm off a wall, away from the material) outliers
    bool inner = true;
    bool outer = true;
    unsigned seed = 1;
};

struct SampledPipe {
    PointCloud cloud;         // with exact unit normals pointing out of the material
    std::vector<Wall> truth;  // kUnknown for outliers
};

/// Surface radius of `wall` at (x, theta), pits included.
inline double SurfaceRadius(const PipeSpec& s, Wall wall, double x, double theta) {
    const double oval = s.ovality * s.r_outer * std::cos(2.0 * theta);
    double r = (wall == Wall::kOuter ? s.r_outer : s.r_inner) + oval;
    for (const Pit& p : s.pits) {
        if (p.wall != wall) continue;
        double dt = std::remainder(theta - p.theta, 2.0 * kPi);
        const double d = std::hypot(x - p.x, dt * r);
        if (d < p.radius) {
            const double c = std::cos(0.5 * kPi * d / p.radius);
            r += (wall == Wall::kOuter ? -1.0 : 1.0) * p.depth * c * c;
        }
    }
    return r;
}

/// Unit normal out of the material at (x, theta) of `wall` (outer: away from the axis).
inline Eigen::Vector3d SurfaceNormal(const PipeSpec& s, Wall wall, double x, double theta) {
    const double e = 1e-4;
    const double r = SurfaceRadius(s, wall, x, theta);
    const double rx =
        (SurfaceRadius(s, wall, x + e, theta) - SurfaceRadius(s, wall, x - e, theta)) / (2 * e);
    const double rt =
        (SurfaceRadius(s, wall, x, theta + e) - SurfaceRadius(s, wall, x, theta - e)) / (2 * e);
    const Eigen::Vector3d er(0.0, std::cos(theta), std::sin(theta));
    const Eigen::Vector3d et(0.0, -std::sin(theta), std::cos(theta));
    Eigen::Vector3d grad = er - rx * Eigen::Vector3d::UnitX() - (rt / r) * et;
    grad.normalize();
    return wall == Wall::kOuter ? grad : -grad;
}

inline SampledPipe SamplePipe(const PipeSpec& s) {
    SampledPipe out;
    std::mt19937 rng(s.seed);
    std::uniform_real_distribution<double> jitter(-0.5, 0.5);
    std::normal_distribution<double> noise(0.0, s.noise > 0.0 ? s.noise : 1.0);
    for (Wall wall : {Wall::kInner, Wall::kOuter}) {
        if ((wall == Wall::kInner && !s.inner) || (wall == Wall::kOuter && !s.outer)) continue;
        const double r0 = wall == Wall::kOuter ? s.r_outer : s.r_inner;
        const int rows = static_cast<int>(std::floor(s.length / s.spacing)) + 1;
        for (int i = 0; i < rows; ++i) {
            double theta = 0.0;
            while (theta < 2.0 * kPi) {
                const double factor = 1.0 + s.density_variation * std::sin(theta);
                const double step = s.spacing / factor / r0;
                const double x = s.x_min + std::clamp((i + jitter(rng)) * s.spacing, 0.0, s.length);
                const double t = theta + jitter(rng) * step;
                theta += step;
                if (wall == Wall::kOuter && t > s.hole_theta_lo && t < s.hole_theta_hi &&
                    x > s.hole_x_lo && x < s.hole_x_hi)
                    continue;
                double r = SurfaceRadius(s, wall, x, t);
                const Eigen::Vector3d n = SurfaceNormal(s, wall, x, t);
                Eigen::Vector3d p(x, r * std::cos(t), r * std::sin(t));
                if (s.noise > 0.0) p += noise(rng) * n;
                out.cloud.points.push_back(p.cast<float>());
                out.cloud.normals.push_back(n.cast<float>());
                out.truth.push_back(wall);
            }
        }
    }
    const auto outliers = static_cast<std::size_t>(s.outlier_fraction * double(out.truth.size()));
    std::uniform_real_distribution<double> ux(s.x_min, s.x_min + s.length), ut(0.0, 2.0 * kPi),
        uoff(8.0, 30.0);
    for (std::size_t k = 0; k < outliers; ++k) {
        const double x = ux(rng), t = ut(rng), off = uoff(rng);
        const bool bore = k % 2 == 0;
        const double r = bore ? SurfaceRadius(s, Wall::kInner, x, t) - off
                              : SurfaceRadius(s, Wall::kOuter, x, t) + off;
        out.cloud.points.emplace_back(float(x), float(r * std::cos(t)), float(r * std::sin(t)));
        out.cloud.normals.emplace_back(0.0f, float(std::cos(t)), float(std::sin(t)));
        out.truth.push_back(Wall::kUnknown);
    }
    return out;
}

/// Keeps the points of one true wall.
inline PointCloud TrueWall(const SampledPipe& pipe, Wall wall) {
    PointCloud out;
    for (std::size_t i = 0; i < pipe.truth.size(); ++i)
        if (pipe.truth[i] == wall) {
            out.points.push_back(pipe.cloud.points[i]);
            out.normals.push_back(pipe.cloud.normals[i]);
        }
    return out;
}

}  // namespace pipewall::test
