#include "pipewall/frame/pipe_frame.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "frame/detail/cylinder_fit.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
constexpr std::size_t kMinFitPoints = 1000;
// The first refinement runs on a small sample, where the direction found by the search may still
// be off by a few hundredths of a degree; the full sample then sharpens it.
constexpr std::size_t kFirstRefinementPoints = 20000;
// Below this share of the fit's points on the walls, the "walls" are a coincidence of the
// geometry, not a pipe.
constexpr double kMinInlierFraction = 0.5;
// Walls closer than this share of the outer radius are one surface the fit split in two.
constexpr double kMinWallGap = 0.002;
// Two wall scans whose own axes differ by more than this were registered imperfectly.
constexpr double kWallAxisAngleWarning = 0.05;  // degrees
constexpr double kWallAxisOffsetWarning = 0.1;  // mm

std::string Num(double v, int digits = 4) {
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, v);
    return buffer;
}

std::string Percent(double fraction) { return Num(100.0 * fraction, 3) + " %"; }

[[noreturn]] void NotAPipe(const std::string& why) { throw InputError("not a pipe: " + why); }

detail::FitSample Restricted(const detail::FitSample& sample, int wall) {
    detail::FitSample out;
    for (std::size_t i = 0; i < sample.points.size(); ++i) {
        if (sample.walls[i] != wall) continue;
        out.points.push_back(sample.points[i]);
        out.walls.push_back(sample.walls[i]);
    }
    return out;
}

struct UnitsDecision {
    LengthUnit unit = LengthUnit::kMillimetre;
    std::string reason;
    bool converted = false;
    bool warn = false;  // converted, or millimetres taken where another unit also fits
};

UnitsDecision DecideUnits(const UnitsParams& params, double outer_radius, double wall_gap) {
    UnitsDecision decision;
    if (params.units) {
        decision.unit = *params.units;
        decision.reason = std::string("given: input.units = ") + UnitName(decision.unit);
        return decision;
    }
    const std::string found = "the fitted outer radius " + Num(outer_radius) + " and wall gap " +
                              Num(wall_gap) + " (file units)";
    std::vector<LengthUnit> fits;
    std::string readings;
    for (LengthUnit unit : kLengthUnits) {
        const double r = outer_radius * MillimetresPer(unit), w = wall_gap * MillimetresPer(unit);
        readings += std::string(readings.empty() ? "" : ", ") + "in " + UnitName(unit) + ": " +
                    Num(r) + " mm radius, " + Num(w) + " mm wall";
        if (r >= params.expected_radius[0] && r <= params.expected_radius[1] &&
            w >= params.expected_wall[0] && w <= params.expected_wall[1]) {
            fits.push_back(unit);
        }
    }
    const std::string range = "a water main has a radius of " + Num(params.expected_radius[0]) +
                              "-" + Num(params.expected_radius[1]) + " mm and a wall of " +
                              Num(params.expected_wall[0]) + "-" + Num(params.expected_wall[1]) +
                              " mm (input.expected_radius, input.expected_wall)";
    if (fits.empty()) {
        throw InputError("input.units: " + found + " fit no unit (" + readings + "); " + range +
                         "; set --set input.units=mm|cm|m|in if this pipe is outside that range");
    }
    const bool mm_fits = fits.front() == LengthUnit::kMillimetre;
    if (fits.size() > 1 && !mm_fits) {
        std::string options, sets;
        for (LengthUnit unit : fits) {
            options += std::string(options.empty() ? "" : " and ") + UnitName(unit) + " (" +
                       Num(outer_radius * MillimetresPer(unit)) + " mm radius, " +
                       Num(wall_gap * MillimetresPer(unit)) + " mm wall)";
            sets += std::string(sets.empty() ? "" : " or ") + "--set input.units=" + UnitName(unit);
        }
        throw InputError("input.units: " + found + " fit more than one unit: " + options +
                         "; rerun with " + sets);
    }
    decision.unit = fits.front();
    decision.converted = decision.unit != LengthUnit::kMillimetre;
    decision.warn = decision.converted || fits.size() > 1;
    decision.reason = "auto: " + found + " fit " + UnitName(decision.unit) + " (" +
                      Num(outer_radius * MillimetresPer(decision.unit)) + " mm radius, " +
                      Num(wall_gap * MillimetresPer(decision.unit)) + " mm wall)";
    if (fits.size() > 1) {
        decision.reason += "; they would also fit";
        for (std::size_t k = 1; k < fits.size(); ++k) {
            decision.reason += std::string(" ") + UnitName(fits[k]);
        }
        decision.reason += ", so set --set input.units=... if millimetres are wrong";
    } else if (decision.converted) {
        decision.reason += std::string("; converted to mm (--set input.units=") +
                           UnitName(decision.unit) + " says so and silences this)";
    }
    return decision;
}

Eigen::Matrix4d Rigid(const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rotation;
    m.topRightCorner<3, 1>() = translation;
    return m;
}

// The pipe frame's axes in input coordinates: x along the axis, y toward θ = 0.
Eigen::Matrix3d PipeAxes(const Eigen::Vector3d& axis, const Eigen::Vector3d& theta_zero) {
    Eigen::Vector3d y;
    if (theta_zero.isZero()) {
        // The smallest rotation taking the axis onto x carries the input's y along.
        const Eigen::Matrix3d turn =
            Eigen::Quaterniond::FromTwoVectors(axis, Eigen::Vector3d::UnitX()).toRotationMatrix();
        y = turn.transpose() * Eigen::Vector3d::UnitY();
    } else {
        y = theta_zero - theta_zero.dot(axis) * axis;
        if (y.norm() < 1e-6 * theta_zero.norm()) {
            throw ConfigError("frame.theta_zero: lies along the fitted pipe axis (" +
                              Num(axis.x()) + ", " + Num(axis.y()) + ", " + Num(axis.z()) +
                              "), so it marks no direction on the cross-section");
        }
    }
    Eigen::Matrix3d rows;
    rows.row(0) = axis.transpose();
    rows.row(1) = y.normalized().transpose();
    rows.row(2) = axis.cross(y.normalized()).transpose();
    return rows;
}

std::size_t TotalPoints(const std::vector<FrameInput>& inputs) {
    std::size_t total = 0;
    for (const FrameInput& in : inputs) total += in.points->size();
    return total;
}

Eigen::Vector3d CentreOf(const std::vector<FrameInput>& inputs, std::size_t target) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    std::size_t count = 0;
    const std::size_t total = TotalPoints(inputs);
    const std::size_t stride = std::max<std::size_t>(1, total / target);
    for (const FrameInput& in : inputs) {
        for (std::size_t i = 0; i < in.points->size(); i += stride) {
            sum += (*in.points)[i].cast<double>() + in.origin;
            ++count;
        }
    }
    return count > 0 ? Eigen::Vector3d(sum / double(count)) : Eigen::Vector3d::Zero();
}

// What a fit must show before its units are judged: two round walls around the whole pipe.
void CheckRoundAndWhole(const detail::TwoWallModel& model, const detail::FitDiagnostics& diag,
                        bool two_files, const FrameParams& params) {
    const double outer = model.radius[1];
    if (!(model.WallGap() > kMinWallGap * outer)) {
        NotAPipe("its two walls merged into one surface in the cylinder fit (radii " +
                 Num(model.radius[0]) + " and " + Num(outer) + ", file units)");
    }
    const double sigma = std::max(model.sigma[0], model.sigma[1]);
    if (sigma > params.max_residual * outer) {
        NotAPipe("the cross-section is not round: the radial residuals of the cylinder fit spread " +
                 Num(sigma) + " (" + Percent(sigma / outer) + " of the outer radius " + Num(outer) +
                 ", file units; frame.max_residual = " + Percent(params.max_residual) + ")");
    }
    const double inliers = double(diag.in_gate) / double(std::max<std::size_t>(1, diag.points));
    if (inliers < kMinInlierFraction) {
        NotAPipe("the cross-section is not two round walls: only " + Percent(inliers) +
                 " of the points lie on the walls of the best-fitting pipe (radii " +
                 Num(model.radius[0]) + " and " + Num(outer) + ", file units)");
    }
    for (int w = 0; w < 2; ++w) {
        if (diag.angular_coverage[w] < params.min_angular_coverage) {
            NotAPipe(std::string("the ") + (w == 0 ? "inner" : "outer") + " wall" +
                     (two_files ? (w == 0 ? " (first file)" : " (second file)") : "") +
                     " covers only " + Percent(diag.angular_coverage[w]) +
                     " of the circumference (frame.min_angular_coverage = " +
                     Percent(params.min_angular_coverage) +
                     "): a partial scan, such as a half pipe seen from one side");
        }
    }
}

void CheckStraight(const detail::FitDiagnostics& diag, const FrameParams& params, double bend_mm,
                   double mm_per_unit) {
    if (bend_mm > params.max_bend) {
        const double length_mm = (diag.axial_end - diag.axial_start) * mm_per_unit;
        // A circular arc of chord L whose middle strays s from the chord turns by about 8 s / L.
        const double bend_deg = 8.0 * bend_mm / std::max(length_mm, 1e-9) * kRadToDeg;
        NotAPipe("not straight: the centres of its axial slices stray up to " + Num(bend_mm) +
                 " mm from one straight axis over its " + Num(length_mm) + " mm (a bend of about " +
                 Num(bend_deg, 3) + " degrees; frame.max_bend = " + Num(params.max_bend) +
                 " mm); map straight sections one at a time");
    }
}

std::vector<detail::FitSource> WorkingSources(const std::vector<FrameInput>& inputs,
                                              const Eigen::Vector3d& centre) {
    std::vector<detail::FitSource> sources;
    for (const FrameInput& in : inputs) {
        detail::FitSource s;
        s.points = in.points;
        s.shift = in.origin - centre;
        s.wall = in.wall == Wall::kInner ? 0 : in.wall == Wall::kOuter ? 1 : -1;
        s.mesh = in.mesh;
        sources.push_back(s);
    }
    return sources;
}

// The axis the walls are looked for around, in working coordinates: the searched one (kAuto),
// else the given frame's x axis (`rigid`: input → pipe frame).
detail::TwoWallModel StartingModel(const detail::FitSample& sample, FrameMode mode,
                                   const Eigen::Matrix4d& rigid, const Eigen::Vector3d& centre) {
    if (mode == FrameMode::kAuto) return detail::SearchAxis(sample);
    detail::TwoWallModel model;
    const Eigen::Matrix3d r = rigid.topLeftCorner<3, 3>();
    const Eigen::Vector3d pipe_origin = -r.transpose() * rigid.topRightCorner<3, 1>();
    model.u = r.transpose() * Eigen::Vector3d::UnitY();
    model.SetDirection(r.transpose() * Eigen::Vector3d::UnitX());
    model.point = pipe_origin - centre;
    model.point -= model.point.dot(model.direction) * model.direction;
    model.radius = {0.0, 0.0};
    return model;
}

void CheckWallsFound(bool walls_found, bool fixed_axis, bool two_files, const UnitsParams& units,
                     const detail::TwoWallModel& model) {
    if (walls_found) return;
    if (fixed_axis) {
        // A given frame needs no fit; only auto units need the radii.
        if (!units.units) {
            throw InputError(
                "input.units: the walls could not be measured around the given "
                "frame's x axis, so their units are unknown; set --set "
                "input.units=mm|cm|m|in");
        }
    } else if (two_files) {
        throw InputError("the first file's wall (median radius " + Num(model.radius[0]) +
                         ") is not inside the second's (" + Num(model.radius[1]) +
                         "): give the bore first, then the outside");
    } else {
        NotAPipe(
            "its radial profile around the best-fitting axis shows one surface, not the two "
            "walls of a pipe (a single wall, a solid or a sphere); pipewall needs the bore and "
            "the outside, in one cloud or as two files (bore first)");
    }
}

// Every stride-th point of `sample`, the stride taken so that about `target` points remain.
detail::FitSample Thinned(const detail::FitSample& sample, std::size_t target) {
    detail::FitSample s;
    const std::size_t stride = std::max<std::size_t>(1, sample.points.size() / target);
    for (std::size_t i = 0; i < sample.points.size(); i += stride) {
        s.points.push_back(sample.points[i]);
        s.walls.push_back(sample.walls[i]);
    }
    return s;
}

// The fitted axis signed as the pipe's +x: not against `x_direction`, or, when that is zero,
// with its largest component positive.
Eigen::Vector3d SignedAxis(const Eigen::Vector3d& fitted, const Eigen::Vector3d& x_direction) {
    Eigen::Vector3d direction = fitted;
    if (x_direction.isZero()) {
        Eigen::Index largest = 0;
        direction.cwiseAbs().maxCoeff(&largest);
        if (direction[largest] < 0.0) direction = -direction;
    } else {
        const double along = direction.dot(x_direction.normalized());
        if (std::abs(along) < 1e-6) {
            throw ConfigError("frame.x_direction: is perpendicular to the fitted pipe axis (" +
                              Num(direction.x()) + ", " + Num(direction.y()) + ", " +
                              Num(direction.z()) + "), so it gives the axis no sign");
        }
        if (along < 0.0) direction = -direction;
    }
    return direction;
}

// The two-wall model in working coordinates, centred near the scan (double sums stay exact at
// survey offsets), and its diagnostics over the scan's points.
struct WorkingFit {
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    detail::FitSample sample;
    detail::TwoWallModel model;
    bool walls_found = false;
    // The pipe frame's axes (rows) in input coordinates; the model measures θ from their y.
    Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
    detail::FitDiagnostics diag;
};

// `rigid`: the given transform from input into the pipe frame (identity for kAuto).
WorkingFit FitWorkingModel(const std::vector<FrameInput>& inputs, const FrameParams& params,
                           const UnitsParams& units, const Eigen::Matrix4d& rigid, bool two_files) {
    WorkingFit fit;
    fit.centre = CentreOf(inputs, 100000);
    const std::vector<detail::FitSource> sources = WorkingSources(inputs, fit.centre);
    fit.sample = detail::TakeSample(sources, std::size_t(params.sample_points));
    fit.model = StartingModel(fit.sample, params.mode, rigid, fit.centre);
    const bool fixed_axis = params.mode != FrameMode::kAuto;
    fit.walls_found = detail::FindWalls(fit.sample, fit.model);
    CheckWallsFound(fit.walls_found, fixed_axis, two_files, units, fit.model);
    if (fit.walls_found) {
        detail::RefineModel(Thinned(fit.sample, kFirstRefinementPoints), fit.model, 15, fixed_axis);
        detail::RefineModel(fit.sample, fit.model, 2, fixed_axis);
    }

    fit.axes = rigid.topLeftCorner<3, 3>();
    if (params.mode == FrameMode::kAuto) {
        const Eigen::Vector3d direction = SignedAxis(fit.model.direction, params.x_direction);
        if (direction.dot(fit.model.direction) < 0.0) {
            fit.model.SetDirection(direction);
            fit.model.s2 = -fit.model.s2;  // v flipped with the axis, so θ did too
        }
        fit.axes = PipeAxes(direction, params.theta_zero);
    }
    if (fit.walls_found) {
        const Eigen::Vector3d y = fit.axes.row(1).transpose();
        detail::TurnBasis(fit.model, std::atan2(y.dot(fit.model.v), y.dot(fit.model.u)));
    }
    fit.diag = fit.walls_found ? detail::Diagnose(sources, fit.model) : detail::FitDiagnostics{};
    return fit;
}

// Working coordinates of the pipe frame's origin on the model's axis.
Eigen::Vector3d WorkingOrigin(const WorkingFit& fit, AxialOrigin x_origin) {
    const detail::TwoWallModel& model = fit.model;
    const Eigen::Vector3d& d = model.direction;
    return x_origin == AxialOrigin::kScanStart
               ? Eigen::Vector3d(model.point + fit.diag.axial_start * d)
               : Eigen::Vector3d(model.point + (-fit.centre - model.point).dot(d) * d);
}

// `origin` and `origin_work`: the pipe frame's origin in input and in working coordinates.
CylinderFit DescribeFit(const WorkingFit& work, const Eigen::Vector3d& origin,
                        const Eigen::Vector3d& origin_work, double bend, std::size_t points) {
    const detail::TwoWallModel& model = work.model;
    const detail::FitDiagnostics& diag = work.diag;
    CylinderFit fit;
    fit.axis_point = origin;
    fit.axis_direction = model.direction;
    fit.inner_radius = model.radius[0];
    fit.outer_radius = model.radius[1];
    fit.ovality = std::hypot(model.c2, model.s2);
    fit.residual_sigma = std::max(model.sigma[0], model.sigma[1]);
    fit.residual_rms = diag.residual_rms;
    fit.inlier_fraction = double(diag.in_gate) / double(std::max<std::size_t>(1, diag.points));
    fit.angular_coverage = std::min(diag.angular_coverage[0], diag.angular_coverage[1]);
    fit.bend = bend;
    const double shift = (origin_work - model.point).dot(model.direction);
    fit.axial_start = diag.axial_start - shift;
    fit.axial_end = diag.axial_end - shift;
    fit.points = points;
    return fit;
}

// How far apart the axes fitted to each wall alone are: the angle, degrees, and the distance at
// the middle of the scan, mm.
struct WallAxesGap {
    double angle_deg;
    double offset;
};

// Each wall alone: two scans registered imperfectly show two axes.
WallAxesGap CompareWallAxes(const WorkingFit& work, double mm) {
    const detail::TwoWallModel& model = work.model;
    std::array<detail::TwoWallModel, 2> alone{model, model};
    for (int w = 0; w < 2; ++w) detail::RefineModel(Restricted(work.sample, w), alone[w], 6, false);
    WallAxesGap gap;
    gap.angle_deg =
        std::acos(std::min(1.0, std::abs(alone[0].direction.dot(alone[1].direction)))) * kRadToDeg;
    const Eigen::Vector3d& d = model.direction;
    const Eigen::Vector3d mid =
        model.point + 0.5 * (work.diag.axial_start + work.diag.axial_end) * d;
    const auto foot = [&](const detail::TwoWallModel& m) {
        return Eigen::Vector3d(m.point + (mid - m.point).dot(m.direction) * m.direction);
    };
    gap.offset = (foot(alone[0]) - foot(alone[1])).norm() * mm;
    return gap;
}

// The walls' ends in the pipe frame whose origin is `origin` (input coordinates).
WallEnds EndsInPipeFrame(const WorkingFit& work, const Eigen::Vector3d& origin, double mm) {
    const detail::TwoWallModel& model = work.model;
    // Axial positions along the model's axis become pipe-frame x.
    const double shift = (model.point + work.centre - origin).dot(model.direction);
    WallEnds ends;
    ends.sectors = detail::kEndSectors;
    for (int w = 0; w < 2; ++w) {
        ends.radius[w] = model.radius[w] * mm;
        for (int k = 0; k < detail::kEndSectors; ++k) {
            ends.start[w].push_back((work.diag.sector_start[w][k] + shift) * mm);
            ends.end[w].push_back((work.diag.sector_end[w][k] + shift) * mm);
        }
    }
    return ends;
}

// The x span, mm, that no sector of the walls a point may belong to cuts: the largest start less
// `margin` and the smallest end plus it, over the sectors whose edges are known (NaN edges keep
// their points). Compared with the same doubles as BeyondItsSector, so a point inside it is one
// that test keeps.
struct KeptSpan {
    double low = -std::numeric_limits<double>::infinity();
    double high = std::numeric_limits<double>::infinity();
};

KeptSpan KeptBySector(const WallEnds& ends, double margin, Wall wall) {
    KeptSpan span;
    for (int w = 0; w < 2; ++w) {
        if ((wall == Wall::kInner && w == 1) || (wall == Wall::kOuter && w == 0)) continue;
        for (int k = 0; k < ends.sectors; ++k) {
            const double low = ends.start[w][k] - margin, high = ends.end[w][k] + margin;
            if (low > span.low) span.low = low;
            if (high < span.high) span.high = high;
        }
    }
    return span;
}

// Whether `p` lies more than `margin` beyond its wall's end in its sector.
bool BeyondItsSector(const Eigen::Vector3f& p, const WallEnds& ends, double margin, Wall wall) {
    const double r = std::hypot(double(p.y()), double(p.z()));
    const int w = wall == Wall::kInner   ? 0
                  : wall == Wall::kOuter ? 1
                  : std::abs(r - ends.radius[0]) <= std::abs(r - ends.radius[1]) ? 0
                                                                                 : 1;
    double theta = std::atan2(double(p.z()), double(p.y()));
    if (theta < 0.0) theta += 2.0 * 3.14159265358979323846;
    const int k =
        std::min(ends.sectors - 1, int(theta / (2.0 * 3.14159265358979323846) * ends.sectors));
    const double start = ends.start[w][k], end = ends.end[w][k];
    // NaN edges compare false: such a sector keeps its points.
    return p.x() < start - margin || p.x() > end + margin;
}

}  // namespace

void FrameParams::Validate() const {
    const auto fail = [](const std::string& key, const std::string& what) {
        throw ConfigError("frame." + key + ": " + what);
    };
    if (!(max_residual > 0.0 && max_residual < 1.0))
        fail("max_residual", "must be in (0, 1), got " + Num(max_residual));
    if (!(min_angular_coverage > 0.0 && min_angular_coverage <= 1.0))
        fail("min_angular_coverage", "must be in (0, 1], got " + Num(min_angular_coverage));
    if (!(max_bend > 0.0) || !std::isfinite(max_bend))
        fail("max_bend", "must be > 0 mm, got " + Num(max_bend));
    if (!(end_margin >= 0.0)) fail("end_margin", "must be >= 0 mm, got " + Num(end_margin));
    if (sample_points < 1000) fail("sample_points", "must be >= 1000, got " + std::to_string(sample_points));
    if (!theta_zero.allFinite()) fail("theta_zero", "must be a finite direction");
    if (!x_direction.allFinite()) fail("x_direction", "must be a finite direction");
    if (mode == FrameMode::kMatrix) {
        if (!matrix.allFinite()) fail("matrix", "must hold finite numbers");
        const Eigen::Matrix3d r = matrix.topLeftCorner<3, 3>();
        const double error = (r.transpose() * r - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
        if (error > 1e-6 || r.determinant() < 0.0) {
            fail("matrix", "the top-left 3x3 block must be a rotation (orthonormal, determinant +1),"
                           " got |R^T R - I| = " + Num(error) + ", det " + Num(r.determinant()));
        }
        if (matrix.row(3) != Eigen::RowVector4d(0, 0, 0, 1)) fail("matrix", "the last row must be 0 0 0 1");
    }
}

void UnitsParams::Validate() const {
    const auto check = [](const char* key, const std::array<double, 2>& range) {
        if (!(range[0] > 0.0 && range[1] > range[0]) || !std::isfinite(range[1])) {
            throw ConfigError(std::string("input.") + key +
                              ": must be [min, max] with 0 < min < max mm, got [" + Num(range[0]) +
                              ", " + Num(range[1]) + "]");
        }
    };
    check("expected_radius", expected_radius);
    check("expected_wall", expected_wall);
}

PipeFrame FitPipeFrame(const std::vector<FrameInput>& inputs, const FrameParams& params,
                       const UnitsParams& units) {
    params.Validate();
    units.Validate();
    const std::size_t total = TotalPoints(inputs);
    const bool two_files = inputs.size() == 2;
    if (total < kMinFitPoints) {
        NotAPipe("only " + std::to_string(total) + " points; at least " +
                 std::to_string(kMinFitPoints) + " are needed to find its axis");
    }
    Eigen::Matrix4d rigid = Eigen::Matrix4d::Identity();  // input → pipe frame, input units
    if (params.mode == FrameMode::kMatrix) rigid = params.matrix;
    const WorkingFit work = FitWorkingModel(inputs, params, units, rigid, two_files);
    const detail::TwoWallModel& model = work.model;
    const Eigen::Matrix3d& axes = work.axes;
    if (params.mode == FrameMode::kAuto) CheckRoundAndWhole(model, work.diag, two_files, params);

    PipeFrame frame;
    frame.mode = params.mode;
    const UnitsDecision decision =
        DecideUnits(units, model.radius[1], model.radius[1] - model.radius[0]);
    frame.units = decision.unit;
    frame.units_reason = decision.reason;
    frame.units_converted = decision.converted;
    if (decision.warn) frame.warnings.push_back("input.units: " + decision.reason);
    const double mm = MillimetresPer(decision.unit);

    // Input coordinates of the pipe frame's origin.
    Eigen::Vector3d origin = -axes.transpose() * rigid.topRightCorner<3, 1>();
    if (params.mode == FrameMode::kAuto) {
        const double bend =
            detail::MeasureBend(work.sample, model, work.diag.axial_start, work.diag.axial_end);
        CheckStraight(work.diag, params, bend * mm, mm);
        const Eigen::Vector3d origin_work = WorkingOrigin(work, params.x_origin);
        origin = origin_work + work.centre;
        rigid = Rigid(axes, -axes * origin);
        frame.fit = DescribeFit(work, origin, origin_work, bend, total);
        if (two_files) {
            const WallAxesGap gap = CompareWallAxes(work, mm);
            frame.wall_axis_angle_deg = gap.angle_deg;
            frame.wall_axis_offset = gap.offset;
            if (gap.angle_deg > kWallAxisAngleWarning || gap.offset > kWallAxisOffsetWarning) {
                frame.warnings.push_back(
                    "the axes fitted to the bore and to the outside alone differ by " +
                    Num(gap.angle_deg, 3) + " degrees and " + Num(gap.offset, 3) +
                    " mm: the two scans may be registered imperfectly (one shared axis is used)");
            }
        }
    }
    if (work.walls_found) frame.ends = EndsInPipeFrame(work, origin, mm);

    const Eigen::Matrix3d rotation = rigid.topLeftCorner<3, 3>();
    const Eigen::Vector3d translation = rigid.topRightCorner<3, 1>();
    frame.to_pipe = Rigid(mm * rotation, mm * translation);
    frame.to_input = Rigid(rotation.transpose() / mm, -rotation.transpose() * translation);
    const Eigen::Vector3d axis = rotation.transpose() * Eigen::Vector3d::UnitX();
    frame.tilt_deg = std::acos(std::min(1.0, std::abs(axis.x()))) * kRadToDeg;
    frame.offset = (origin - origin.dot(axis) * axis).norm() * mm;
    return frame;
}

std::size_t RemoveBeyondEnds(PointCloud& cloud, const PipeFrame& frame, double margin,
                             Wall wall) {
    const WallEnds& ends = frame.ends;
    if (ends.sectors == 0 || !std::isfinite(margin)) return 0;
    const std::size_t n = cloud.points.size();
    const KeptSpan kept_span = KeptBySector(ends, margin, wall);
    // Judged in parallel, then compacted in order.
    std::vector<std::uint8_t> beyond(n);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            const Eigen::Vector3f& p = cloud.points[i];
            // Most points lie between the ends of every sector: no angle (two transcendentals)
            // is needed to keep them.
            if (!(p.x() < kept_span.low) && !(p.x() > kept_span.high)) continue;
            beyond[i] = BeyondItsSector(p, ends, margin, wall);
        }
    });
    const bool normals = cloud.has_normals();
    std::size_t kept = 0;
    for (std::size_t i = 0; i < n; ++i) {
        if (beyond[i]) continue;
        cloud.points[kept] = cloud.points[i];
        if (normals) cloud.normals[kept] = cloud.normals[i];
        ++kept;
    }
    cloud.points.resize(kept);
    if (normals) cloud.normals.resize(kept);
    return n - kept;
}

std::vector<Eigen::Vector3f> ToPipeFrame(std::vector<Eigen::Vector3f> points,
                                         const Eigen::Vector3d& origin, const PipeFrame& frame) {
    const Eigen::Matrix3d a = frame.to_pipe.topLeftCorner<3, 3>();
    // The origin's part of the translation is summed once, in double.
    const Eigen::Vector3d b = a * origin + frame.to_pipe.topRightCorner<3, 1>();
    // In place: a moved-in cloud needs no fresh pages (2 M points: 24 MB, ~6 000 page faults).
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            points[i] = (a * points[i].cast<double>() + b).cast<float>();
        }
    });
    return points;
}

std::vector<Eigen::Vector3f> NormalsToPipeFrame(const std::vector<Eigen::Vector3f>& normals,
                                                const PipeFrame& frame) {
    const Eigen::Matrix3d scaled = frame.to_pipe.topLeftCorner<3, 3>();
    const Eigen::Matrix3d r = scaled / scaled.col(0).norm();
    std::vector<Eigen::Vector3f> out(normals.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, normals.size()), [&](const auto& range) {
        for (std::size_t i = range.begin(); i != range.end(); ++i) {
            out[i] = (r * normals[i].cast<double>()).normalized().cast<float>();
        }
    });
    return out;
}

}  // namespace pipewall
