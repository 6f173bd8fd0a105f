#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "pipewall/types.h"

namespace pipewall::detail {

/// One input cloud seen by the fit: its points plus `shift` (double) are the working
/// coordinates, which are centred near the scan so that double sums stay well conditioned.
struct FitSource {
    const std::vector<Eigen::Vector3f>* points = nullptr;
    Eigen::Vector3d shift = Eigen::Vector3d::Zero();
    /// -1 = either wall (told apart by radius), 0 = inner, 1 = outer.
    int wall = -1;
    /// Mesh vertices (see FrameInput::mesh).
    bool mesh = false;
};

/// Two coaxial walls r_w(θ) = R_w (1 + c2 cos 2θ + s2 sin 2θ) around the line through `point`
/// along `direction`; θ is measured from `u` toward `v` (u, v, direction orthonormal).
struct TwoWallModel {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
    Eigen::Vector3d u = Eigen::Vector3d::UnitY();
    Eigen::Vector3d v = Eigen::Vector3d::UnitZ();
    std::array<double, 2> radius{0.0, 0.0};
    double c2 = 0.0;
    double s2 = 0.0;
    /// Robust residual spread of each wall (1.4826 × MAD), working units.
    std::array<double, 2> sigma{0.0, 0.0};

    /// Sets `direction` (normalised) and a matching u, v.
    void SetDirection(const Eigen::Vector3d& d);
    double WallGap() const { return radius[1] - radius[0]; }
    /// A point belongs to a wall when its residual is within this of the wall's model.
    double Gate() const;
};

/// How one point relates to the model.
struct PointFit {
    double axial = 0.0;     ///< position along the axis from `point`
    double residual = 0.0;  ///< radial distance − the wall's model radius
    double cos_theta = 1.0;
    double sin_theta = 0.0;
    int wall = -1;          ///< the wall it was measured against
    bool in_gate = false;
};

PointFit MeasurePoint(const TwoWallModel& model, const Eigen::Vector3d& p, int known_wall);

/// Every `stride`-th point of the sources in working coordinates, with its source's wall.
struct FitSample {
    std::vector<Eigen::Vector3d> points;
    std::vector<std::int8_t> walls;
};
FitSample TakeSample(const std::vector<FitSource>& sources, std::size_t target);

/// The direction whose projection of `sample` is closest to a circle (trimmed variance of the
/// radial distances around a Kasa circle fit): a search over the hemisphere, then a pattern
/// search. Also sets `point` (the circle's centre) and both radii to the circle's radius.
TwoWallModel SearchAxis(const FitSample& sample);

/// Places the two walls at the two dominant peaks of the radial residuals around `model` (or
/// at each labelled wall's median radius). Returns false when only one wall is found.
bool FindWalls(const FitSample& sample, TwoWallModel& model);

/// Robust (Huber) Gauss-Newton refinement of the model on `sample`: the axis (unless
/// `fix_axis`), both radii and the ovality. A wall with no point keeps its radius.
void RefineModel(const FitSample& sample, TwoWallModel& model, int iterations, bool fix_axis);

/// What one pass over the sources' points (up to a million, taken evenly) says about the model.
struct FitDiagnostics {
    std::size_t points = 0;  ///< points examined
    std::size_t in_gate = 0;
    /// Share of 5° sectors holding wall points, per wall.
    std::array<double, 2> angular_coverage{0.0, 0.0};
    std::array<std::size_t, 2> wall_points{0, 0};
    double residual_rms = 0.0;
    /// Axial extent of the walls (density edges, not the extreme points: debris beyond an end
    /// and stray points do not move them), from `model.point`.
    double axial_start = 0.0;
    double axial_end = 0.0;
    /// The same edges per wall and per kEndSectors equal sectors of θ (measured from `u`): each
    /// end's plane fitted to the sectors' own edges, which may pull each sector's by a little.
    std::array<std::vector<double>, 2> sector_start;
    std::array<std::vector<double>, 2> sector_end;
};
inline constexpr int kEndSectors = 36;
FitDiagnostics Diagnose(const std::vector<FitSource>& sources, const TwoWallModel& model);

/// The model seen from a basis turned by `angle` about the axis (u toward v): the ovality's
/// harmonics follow, so the same walls are described.
void TurnBasis(TwoWallModel& model, double angle);

/// Largest distance from the axis of the centres fitted to axial slices of `sample`.
double MeasureBend(const FitSample& sample, const TwoWallModel& model, double axial_start,
                   double axial_end);

}  // namespace pipewall::detail
