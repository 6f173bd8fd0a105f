#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <random>

#include "pipewall/error.h"
#include "pipewall/synth/synth_pipe.h"
#include "synth/detail/synth_internal.h"

namespace pipewall {
namespace {

using detail::ToText;
using detail::WrapAngleDifference;

template <typename T>
void Require(bool ok, const char* key, const char* what, const T& value) {
    if (!ok)
        throw ConfigError(std::string("synth: ") + key + " " + what + ", got " + ToText(value));
}

// Pits and holes are placed on the inner nominal radius: arcs there are the shortest, so supports
// apart on it are apart on both walls.
double SurfaceDistanceSquared(double dx, double dtheta, double radius) {
    const double arc = radius * WrapAngleDifference(dtheta);
    return dx * dx + arc * arc;
}

}  // namespace

void SynthParams::Validate() const {
    Require(length > 0.0 && std::isfinite(length), "length", "must be > 0", length);
    Require(outer_radius > 0.0 && std::isfinite(outer_radius), "outer_radius", "must be > 0",
            outer_radius);
    Require(wall > 0.0 && wall < outer_radius, "wall", "must be > 0 and < outer_radius", wall);
    Require(outer_pits >= 0, "outer_pits", "must be >= 0", outer_pits);
    Require(inner_pits >= 0, "inner_pits", "must be >= 0", inner_pits);
    Require(pit_depth_min > 0.0, "pit_depth_min", "must be > 0", pit_depth_min);
    Require(pit_depth_max >= pit_depth_min && std::isfinite(pit_depth_max), "pit_depth_max",
            "must be >= pit_depth_min", pit_depth_max);
    Require(pit_width_min > 0.0, "pit_width_min", "must be > 0", pit_width_min);
    Require(pit_width_max >= pit_width_min && std::isfinite(pit_width_max), "pit_width_max",
            "must be >= pit_width_min", pit_width_max);
    Require(std::abs(ovality) < 0.5, "ovality", "must be in (-0.5, 0.5)", ovality);
    Require(pit_min_curvature_radius >= 0.0 && std::isfinite(pit_min_curvature_radius),
            "pit_min_curvature_radius", "must be >= 0", pit_min_curvature_radius);
    Require(min_wall_fraction > 0.0 && min_wall_fraction < 1.0 - std::abs(ovality),
            "min_wall_fraction", "must be in (0, 1 - |ovality|)", min_wall_fraction);
    Require(noise >= 0.0 && std::isfinite(noise), "noise", "must be >= 0", noise);
    Require(points >= 1, "points", "must be >= 1", points);
    Require(density_ratio >= 1.0 && density_ratio <= 10.0, "density_ratio", "must be in [1, 10]",
            density_ratio);
    Require(end_outlier_clusters >= 0, "end_outlier_clusters", "must be >= 0",
            end_outlier_clusters);
    Require(sparse_outliers >= 0.0 && sparse_outliers <= 0.5, "sparse_outliers",
            "must be in [0, 0.5]", sparse_outliers);
    Require(holes >= 0, "holes", "must be >= 0", holes);
    Require(hole_radius_min > 0.0, "hole_radius_min", "must be > 0", hole_radius_min);
    Require(hole_radius_max >= hole_radius_min, "hole_radius_max", "must be >= hole_radius_min",
            hole_radius_max);
    Require(holes == 0 || 2.0 * hole_radius_max < length, "hole_radius_max",
            "must be < length / 2 when there are holes", hole_radius_max);
    Require(mesh_dx > 0.0 && mesh_dx <= length, "mesh_dx", "must be in (0, length]", mesh_dx);
    Require(mesh_dtheta_deg > 0.0 && mesh_dtheta_deg <= 30.0, "mesh_dtheta_deg",
            "must be in (0, 30]", mesh_dtheta_deg);
    Require(map_dx > 0.0 && map_dx <= length, "map_dx", "must be in (0, length]", map_dx);
    Require(map_dtheta_deg > 0.0 && map_dtheta_deg <= 30.0, "map_dtheta_deg", "must be in (0, 30]",
            map_dtheta_deg);
    Require(cluster_points_min >= 1, "cluster_points_min", "must be >= 1", cluster_points_min);
    Require(cluster_points_max >= cluster_points_min, "cluster_points_max",
            "must be >= cluster_points_min", cluster_points_max);
    Require(cluster_sigma_min > 0.0, "cluster_sigma_min", "must be > 0", cluster_sigma_min);
    Require(cluster_sigma_max >= cluster_sigma_min && std::isfinite(cluster_sigma_max),
            "cluster_sigma_max", "must be >= cluster_sigma_min", cluster_sigma_max);
    Require(cluster_wall_distance_min > 0.0, "cluster_wall_distance_min", "must be > 0",
            cluster_wall_distance_min);
    Require(cluster_wall_distance_max >= cluster_wall_distance_min &&
                cluster_wall_distance_max < outer_radius - wall,
            "cluster_wall_distance_max", "must be >= cluster_wall_distance_min and < the bore radius",
            cluster_wall_distance_max);
    Require(cluster_end_distance_min > 0.0, "cluster_end_distance_min", "must be > 0",
            cluster_end_distance_min);
    Require(cluster_end_distance_max >= cluster_end_distance_min &&
                std::isfinite(cluster_end_distance_max),
            "cluster_end_distance_max", "must be >= cluster_end_distance_min",
            cluster_end_distance_max);
    Require(pose_axis.allFinite() && pose_axis.norm() > 0.0, "pose_axis",
            "must be a non-zero vector", pose_axis.norm());
    Require(std::isfinite(pose_angle_deg), "pose_angle_deg", "must be finite", pose_angle_deg);
    Require(pose_translation.allFinite(), "pose_translation", "must be finite",
            pose_translation.norm());
}

Eigen::Matrix4d SynthParams::PoseMatrix() const {
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    pose.topLeftCorner<3, 3>() =
        Eigen::AngleAxisd(pose_angle_deg * M_PI / 180.0, pose_axis.normalized()).toRotationMatrix();
    pose.topRightCorner<3, 1>() = pose_translation;
    const double scale = 1.0 / MillimetresPer(units);
    pose.topRows<3>() *= scale;
    return pose;
}

bool SynthParams::Posed() const {
    return pose_angle_deg != 0.0 || !pose_translation.isZero() || units != LengthUnit::kMillimetre;
}

PipeModel::PipeModel(double length, double outer_radius, double wall, double ovality,
                     std::vector<SynthPit> pits, std::vector<SynthHole> holes)
    : length_(length),
      outer_radius_(outer_radius),
      inner_radius_(outer_radius - wall),
      ovality_(ovality),
      pits_(std::move(pits)),
      holes_(std::move(holes)) {
    Require(length > 0.0, "length", "must be > 0", length);
    Require(wall > 0.0 && wall < outer_radius, "wall", "must be > 0 and < outer_radius", wall);
    Require(std::abs(ovality) < 0.5, "ovality", "must be in (-0.5, 0.5)", ovality);
    for (const SynthPit& pit : pits_) {
        Require(pit.width > 0.0, "pit width", "must be > 0", pit.width);
    }
}

double PipeModel::PitDepth(Wall wall, double x, double theta) const {
    const double nominal = NominalRadius(wall);
    double depth = 0.0;
    for (const SynthPit& pit : pits_) {
        if (pit.wall != wall) continue;
        const double h = 0.5 * pit.width;
        const double dx = x - pit.x;
        if (std::abs(dx) >= h) continue;
        const double s2 = SurfaceDistanceSquared(dx, theta - pit.theta, nominal);
        if (s2 >= h * h) continue;
        const double t = 1.0 - s2 / (h * h);
        depth += pit.depth * t * t * t;
    }
    return depth;
}

double PipeModel::Radius(Wall wall, double x, double theta) const {
    const double sign = wall == Wall::kOuter ? -1.0 : 1.0;
    return (NominalRadius(wall) + sign * PitDepth(wall, x, theta)) *
           (1.0 + ovality_ * std::cos(2.0 * theta));
}

Eigen::Vector3d PipeModel::RadiusAndGradient(Wall wall, double x, double theta) const {
    const double nominal = NominalRadius(wall);
    double depth = 0.0, depth_x = 0.0, depth_theta = 0.0;
    for (const SynthPit& pit : pits_) {
        if (pit.wall != wall) continue;
        const double h = 0.5 * pit.width;
        const double dx = x - pit.x;
        if (std::abs(dx) >= h) continue;
        const double arc = nominal * WrapAngleDifference(theta - pit.theta);
        const double s2 = dx * dx + arc * arc;
        if (s2 >= h * h) continue;
        const double t = 1.0 - s2 / (h * h);
        depth += pit.depth * t * t * t;
        // d/ds² of d·t³ is −3 d t² / h²; ∂s²/∂x = 2Δx, ∂s²/∂θ = 2·arc·R_nom.
        const double ds2 = -3.0 * pit.depth * t * t / (h * h);
        depth_x += ds2 * 2.0 * dx;
        depth_theta += ds2 * 2.0 * arc * nominal;
    }
    const double sign = wall == Wall::kOuter ? -1.0 : 1.0;
    const double base = nominal + sign * depth;
    const double oval = 1.0 + ovality_ * std::cos(2.0 * theta);
    return {base * oval, sign * depth_x * oval,
            sign * depth_theta * oval - base * 2.0 * ovality_ * std::sin(2.0 * theta)};
}

bool PipeModel::InHole(double x, double theta, Wall wall) const {
    const double nominal = NominalRadius(wall);
    for (const SynthHole& hole : holes_) {
        if (hole.wall != wall || std::abs(x - hole.x) >= hole.radius) continue;
        if (SurfaceDistanceSquared(x - hole.x, theta - hole.theta, nominal) <
            hole.radius * hole.radius) {
            return true;
        }
    }
    return false;
}

Eigen::Vector3d PipeModel::SurfacePoint(Wall wall, double x, double theta) const {
    const double r = Radius(wall, x, theta);
    return {x, r * std::cos(theta), r * std::sin(theta)};
}

Eigen::Vector3d PipeModel::SurfaceNormal(Wall wall, double x, double theta) const {
    const Eigen::Vector3d g = RadiusAndGradient(wall, x, theta);
    const double c = std::cos(theta), s = std::sin(theta);
    const Eigen::Vector3d along_x(1.0, g[1] * c, g[1] * s);
    const Eigen::Vector3d along_theta(0.0, g[2] * c - g[0] * s, g[2] * s + g[0] * c);
    // ∂θ × ∂x points away from the axis.
    const Eigen::Vector3d outward = along_theta.cross(along_x).normalized();
    return wall == Wall::kOuter ? outward : Eigen::Vector3d(-outward);
}

PipeModel MakePipeModel(const SynthParams& params) {
    params.Validate();
    constexpr int kAttempts = 2000;
    const double inner_nominal = params.outer_radius - params.wall;
    // The thinnest wall, (wall − d)(1 − |ε|), must stay >= min_wall_fraction · wall; supports
    // never overlap, so one pit's depth is the whole loss there.
    const double max_depth =
        params.wall - params.min_wall_fraction * params.wall / (1.0 - std::abs(params.ovality));

    std::mt19937_64 pit_rng = detail::MakeRandomStream(params.seed, detail::kPitStream);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<SynthPit> pits;
    const int pit_count = params.outer_pits + params.inner_pits;
    for (int k = 0; k < pit_count; ++k) {
        bool placed = false;
        for (int attempt = 0; attempt < kAttempts && !placed; ++attempt) {
            SynthPit pit;
            pit.wall = k < params.outer_pits ? Wall::kOuter : Wall::kInner;
            pit.x = params.length * unit(pit_rng);
            pit.theta = 2.0 * M_PI * unit(pit_rng);
            pit.width = params.pit_width_min +
                        (params.pit_width_max - params.pit_width_min) * unit(pit_rng);
            pit.depth = std::min(max_depth,
                                 params.pit_depth_min +
                                     (params.pit_depth_max - params.pit_depth_min) * unit(pit_rng));
            // The bottom of d·(1 − (s/h)²)³ has curvature radius h² / (6 d).
            if (params.pit_min_curvature_radius > 0.0) {
                const double h = 0.5 * pit.width;
                pit.depth = std::min(pit.depth, h * h / (6.0 * params.pit_min_curvature_radius));
            }
            placed = std::all_of(pits.begin(), pits.end(), [&](const SynthPit& other) {
                const double reach = 0.5 * (pit.width + other.width);
                return SurfaceDistanceSquared(pit.x - other.x, pit.theta - other.theta,
                                              inner_nominal) >= reach * reach;
            });
            if (placed) pits.push_back(pit);
        }
        Require(placed, "outer_pits + inner_pits",
                "must fit on the pipe without overlapping supports", pit_count);
    }

    std::mt19937_64 hole_rng = detail::MakeRandomStream(params.seed, detail::kHoleStream);
    std::vector<SynthHole> holes;
    for (int k = 0; k < params.holes; ++k) {
        bool placed = false;
        for (int attempt = 0; attempt < kAttempts && !placed; ++attempt) {
            SynthHole hole;
            hole.wall = k % 2 == 0 ? Wall::kOuter : Wall::kInner;
            // Stratified radii: hole k draws from the k-th sub-range.
            hole.radius =
                params.hole_radius_min + (params.hole_radius_max - params.hole_radius_min) *
                                             (k + unit(hole_rng)) / params.holes;
            hole.x = hole.radius + (params.length - 2.0 * hole.radius) * unit(hole_rng);
            hole.theta = 2.0 * M_PI * unit(hole_rng);
            placed = std::all_of(holes.begin(), holes.end(), [&](const SynthHole& other) {
                // 1 mm of scanned wall between holes keeps them separate regions on the map.
                const double reach = hole.radius + other.radius + 1.0;
                return SurfaceDistanceSquared(hole.x - other.x, hole.theta - other.theta,
                                              inner_nominal) >= reach * reach;
            });
            if (placed) holes.push_back(hole);
        }
        Require(placed, "holes", "must fit on the pipe without overlapping", params.holes);
    }
    return PipeModel(params.length, params.outer_radius, params.wall, params.ovality,
                     std::move(pits), std::move(holes));
}

DensityField::DensityField(double length, double ratio, std::uint64_t seed) : ratio_(ratio) {
    Require(length > 0.0, "length", "must be > 0", length);
    Require(ratio >= 1.0, "density_ratio", "must be >= 1", ratio);
    // A few low-frequency waves (cycles over the length, turns around the axis): smooth like a
    // hand-held scanner's uneven sweep speed, never a lattice.
    struct Wave {
        double cycles;
        int turns;
        double amplitude;
    };
    constexpr Wave kWaves[] = {
        {1.0, 0, 1.0}, {0.0, 1, 0.8}, {1.5, 1, 0.6}, {0.5, 2, 0.5}, {2.5, 0, 0.3}};
    std::mt19937_64 rng = detail::MakeRandomStream(seed, detail::kDensityStream);
    std::uniform_real_distribution<double> phase(0.0, 2.0 * M_PI);
    for (const Wave& w : kWaves) {
        terms_.push_back({2.0 * M_PI * w.cycles / length, w.turns, phase(rng), w.amplitude});
    }
    // Normalise the raw sum over the pipe's own domain so the requested ratio is reached there.
    constexpr int kSteps = 256;
    g_min_ = std::numeric_limits<double>::infinity();
    g_max_ = -g_min_;
    for (int i = 0; i <= kSteps; ++i) {
        for (int j = 0; j < kSteps; ++j) {
            const double g = Raw(length * i / kSteps, 2.0 * M_PI * j / kSteps);
            g_min_ = std::min(g_min_, g);
            g_max_ = std::max(g_max_, g);
        }
    }
}

double DensityField::Raw(double x, double theta) const {
    double g = 0.0;
    for (const Term& t : terms_) g += t.amplitude * std::sin(t.kx * x + t.ktheta * theta + t.phase);
    return g;
}

double DensityField::operator()(double x, double theta) const {
    if (ratio_ == 1.0 || g_max_ <= g_min_) return 1.0;
    const double u = std::clamp((Raw(x, theta) - g_min_) / (g_max_ - g_min_), 0.0, 1.0);
    return std::exp(std::log(ratio_) * u);
}

}  // namespace pipewall
