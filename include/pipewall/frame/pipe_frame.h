#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "pipewall/types.h"
#include "pipewall/units.h"

namespace pipewall {

// The pipe frame (DESIGN §3): the axis is the x axis, θ = atan2(z, y), millimetres. A real scan
// arrives in its scanner's frame and units; FitPipeFrame finds the rigid transform and the scale
// that bring it into the pipe frame, or refuses a scan that is not a measurable pipe.

/// How a run finds its pipe frame.
enum class FrameMode {
    kAuto,      ///< fitted to the scan (robust two-wall cylinder fit); the default
    kIdentity,  ///< the input is in the pipe frame already (only its units may change)
    kMatrix,    ///< FrameParams::matrix maps the input into the pipe frame
};

/// Where x = 0 lies along the fitted axis.
enum class AxialOrigin {
    kScanStart,  ///< at the walls' axial start, so the map's x runs from 0 to the scan's length
    kInput,      ///< at the foot of the input's origin on the axis
};

/// Parameters of the frame (the `frame` config section).
struct FrameParams {
    FrameMode mode = FrameMode::kAuto;
    /// kMatrix: the rigid transform from input coordinates (input units) into the pipe frame,
    /// before the unit scale; its top-left 3x3 block must be a rotation (|R^T R - I| < 1e-6).
    Eigen::Matrix4d matrix = Eigen::Matrix4d::Identity();
    /// kAuto: a direction in the input frame that θ = 0 (the pipe frame's +y) points to, once
    /// projected onto the cross-section, e.g. (0, 0, 1) for "12 o'clock" with a z-up scanner.
    /// Zero (the default): the pipe frame is the input frame turned by the smallest rotation that
    /// takes the fitted axis onto x, so a scan already in the pipe frame keeps its θ.
    Eigen::Vector3d theta_zero = Eigen::Vector3d::Zero();
    /// kAuto: a direction in the input frame the pipe's +x must not point against (only its
    /// sign is used). Zero (the default): the fitted axis is signed so that its largest
    /// component in the input frame is positive, so a scan along +x keeps its direction.
    Eigen::Vector3d x_direction = Eigen::Vector3d::Zero();
    /// kAuto: where x = 0 lies on the axis.
    AxialOrigin x_origin = AxialOrigin::kScanStart;
    /// Largest robust spread (1.4826 × MAD) of the radial residuals of the cylinder fit, as a
    /// fraction of the outer radius, (0, 1). Round pipes with pits and ovality stay near 1e-4;
    /// a box section is at 3e-2.
    double max_residual = 0.01;
    /// Smallest fraction of the circumference each wall's points must cover (5° sectors),
    /// (0, 1]. A half pipe seen from one side covers 0.5 at most.
    double min_angular_coverage = 0.6;
    /// Largest distance of an axial slice's fitted centre from the straight axis, mm, > 0: a
    /// pipe bent more than this has no single straight axis for its rays.
    double max_bend = 2.0;
    /// Points of the scan the fit's search and refinements use (taken evenly), >= 1000; the
    /// diagnostics (coverage, axial ends) use every point.
    int sample_points = 200000;
    /// Points more than this beyond their wall's end (WallEnds) are debris and removed before the
    /// filters, mm, >= 0 (infinity keeps them).
    double end_margin = 0.5;

    /// Throws ConfigError naming `frame.<key>`.
    void Validate() const;
};

/// Unit handling (the `input` config section).
struct UnitsParams {
    /// The file's length unit; nullopt = "auto": recognised from the fitted radius and wall gap.
    std::optional<LengthUnit> units;
    /// The [min, max] outer radius and wall gap a water main can have, mm (DESIGN §5: 75-1,200 mm
    /// bore, walls of about 5-40 mm); "auto" accepts the units in which both fall in range.
    std::array<double, 2> expected_radius{30.0, 650.0};
    std::array<double, 2> expected_wall{2.0, 45.0};

    /// Throws ConfigError naming `input.<key>`.
    void Validate() const;
};

/// One input of the fit: a cloud's points or a mesh's vertices. Their file coordinates are
/// `origin` + each point, in the file's units (see PlacedPointCloud).
struct FrameInput {
    const std::vector<Eigen::Vector3f>* points = nullptr;
    Eigen::Vector3d origin = Eigen::Vector3d::Zero();
    /// kUnknown: both walls, told apart by the fit; kInner / kOuter: a file holding one wall.
    Wall wall = Wall::kUnknown;
    /// A mesh's vertices: exact surface points on a regular pattern, not a scan's samples, so
    /// the walls' axial extent is that of the vertices themselves.
    bool mesh = false;
};

/// The robust cylinder fit of a scan, in the input frame and units.
struct CylinderFit {
    /// A point on the axis (at x = 0 of the pipe frame) and the axis direction, unit length,
    /// signed so that its largest component is positive.
    Eigen::Vector3d axis_point = Eigen::Vector3d::Zero();
    Eigen::Vector3d axis_direction = Eigen::Vector3d::UnitX();
    /// Mean radii of the walls; the wall gap is their difference.
    double inner_radius = 0.0;
    double outer_radius = 0.0;
    /// Ovality ε of r(θ) = R (1 + ε cos 2(θ − θ_ε)), both walls.
    double ovality = 0.0;
    /// Robust spread (1.4826 × MAD) of the radial residuals of the wall points, and their RMS.
    double residual_sigma = 0.0;
    double residual_rms = 0.0;
    /// Share of the fit's points within the walls' gates (the rest: debris, outliers).
    double inlier_fraction = 0.0;
    /// Smallest share of the circumference covered by a wall (5° sectors).
    double angular_coverage = 0.0;
    /// Largest distance of an axial slice's centre from the axis (bend), input units.
    double bend = 0.0;
    /// Axial extent of the wall points from the axis point, input units.
    double axial_start = 0.0;
    double axial_end = 0.0;
    /// Points of the inputs.
    std::size_t points = 0;
};

/// Where each wall's points start and end along the axis, in the pipe frame (mm), per angular
/// sector (sector k spans θ in [k, k + 1) · 2π / sectors): the edges of the wall's point density,
/// not its extreme points, so debris beyond an end does not move them. NaN where a sector holds
/// too few points to tell.
struct WallEnds {
    int sectors = 0;
    std::array<std::vector<double>, 2> start;  ///< [inner, outer]
    std::array<std::vector<double>, 2> end;
    /// The walls' model radii at θ = 0, mm, which tell a point's nearest wall.
    std::array<double, 2> radius{0.0, 0.0};
};

/// The frame a run works in.
struct PipeFrame {
    FrameMode mode = FrameMode::kAuto;
    LengthUnit units = LengthUnit::kMillimetre;
    /// How `units` was decided (given, or what auto found), for the summary and the warning.
    std::string units_reason;
    /// True when auto units found a unit other than millimetres (the run converts and warns).
    bool units_converted = false;
    /// Input coordinates (input units) → pipe frame (mm), and back: p_pipe = to_pipe · p_input.
    Eigen::Matrix4d to_pipe = Eigen::Matrix4d::Identity();
    Eigen::Matrix4d to_input = Eigen::Matrix4d::Identity();
    /// Angle between the axis and the input's x axis, degrees, and the distance of the axis from
    /// the input's origin, mm: how far the input was from the pipe frame.
    double tilt_deg = 0.0;
    double offset = 0.0;
    /// kAuto: the fit (input units).
    std::optional<CylinderFit> fit;
    /// The walls' axial ends (empty, sectors = 0, when the walls could not be measured).
    WallEnds ends;
    /// Two files: the angle (degrees) and the offset (mm, at the middle of the scan) between the
    /// axes fitted to each wall alone: how well the bore and outside scans were registered.
    std::optional<double> wall_axis_angle_deg;
    std::optional<double> wall_axis_offset;
    /// What the run should tell its user and carry on after: a unit conversion, millimetres
    /// chosen where another unit would also fit, two wall scans whose axes disagree.
    std::vector<std::string> warnings;
};

/// Finds the pipe frame of `inputs` (one cloud with both walls, or the bore and the outside as
/// two clouds), following `params.mode`, and the units following `units`. kAuto: axis direction
/// from a search over directions by circle fits of the projected points, then a robust
/// (Huber-weighted) Gauss-Newton fit of both walls sharing one axis, with per-wall radius and a
/// shared ovality, on `sample_points` points and finally on all of them. Deterministic.
///
/// Throws InputError with the reason when the scan is not a measurable pipe: fewer than 1,000
/// points, no two walls (one surface, a solid, a sphere), a cross-section that is not round
/// (residual above max_residual: a box), a wall covering less than min_angular_coverage of the
/// circumference (a half pipe), a bend above max_bend, or units that auto cannot decide (the
/// message lists the candidates and the `--set input.units=...` to use). Throws ConfigError on
/// bad params.
PipeFrame FitPipeFrame(const std::vector<FrameInput>& inputs, const FrameParams& params,
                       const UnitsParams& units);

/// `points` (file coordinates origin + point) in the pipe frame, computed in double and stored
/// as float: kilometre offsets cost no precision. Moved in, the points are transformed in place.
std::vector<Eigen::Vector3f> ToPipeFrame(std::vector<Eigen::Vector3f> points,
                                         const Eigen::Vector3d& origin, const PipeFrame& frame);

/// Removes the points of `cloud` (pipe frame, mm) that lie more than `margin` mm beyond the end
/// of their wall's sector (WallEnds; the nearest wall by radius, or `wall` when known): debris
/// beyond the pipe's ends, which the walls' surfaces would otherwise reach out to. Sectors whose
/// ends are unknown keep their points. Returns how many points were removed (normals follow).
std::size_t RemoveBeyondEnds(PointCloud& cloud, const PipeFrame& frame, double margin,
                             Wall wall = Wall::kUnknown);

/// Normals turned into the pipe frame (rotation only).
std::vector<Eigen::Vector3f> NormalsToPipeFrame(const std::vector<Eigen::Vector3f>& normals,
                                                const PipeFrame& frame);

}  // namespace pipewall
