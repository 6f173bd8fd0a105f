#include "frame/detail/cylinder_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

namespace pipewall::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMadToSigma = 1.4826;
constexpr int kSectors = 72;  // 5° each
// The search's point budgets: a few thousand points place a circle to a fraction of a degree;
// the pattern search that follows sharpens it on more.
constexpr std::size_t kSearchPoints = 4000;
constexpr std::size_t kPatternPoints = 20000;
constexpr int kSearchDirections = 2000;  // ~3.2° apart over the hemisphere
// Share of the projected points whose squared circle residuals the search averages: debris,
// sparse outliers and pits fall in the discarded tail.
constexpr double kKeptShare = 0.8;

Eigen::Vector3d AnyPerpendicular(const Eigen::Vector3d& d) {
    const Eigen::Vector3d a =
        std::abs(d.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
    return (a - a.dot(d) * d).normalized();
}

struct Circle {
    double a = 0.0, b = 0.0, r = 0.0;
    bool ok = false;
};

// Kasa's algebraic circle fit: x² + y² + D x + E y + F = 0 in the least-squares sense.
Circle KasaFit(const std::vector<Eigen::Vector2d>& xy) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& p : xy) {
        const Eigen::Vector3d row(p.x(), p.y(), 1.0);
        normal += row * row.transpose();
        rhs -= p.squaredNorm() * row;
    }
    const Eigen::Vector3d def = normal.ldlt().solve(rhs);
    Circle c;
    c.a = -0.5 * def.x();
    c.b = -0.5 * def.y();
    const double r2 = c.a * c.a + c.b * c.b - def.z();
    c.ok = def.allFinite() && r2 > 0.0;
    c.r = c.ok ? std::sqrt(r2) : 0.0;
    return c;
}

double Median(std::vector<double>& v) {
    if (v.empty()) return 0.0;
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

// How far `points` projected along `d` are from a circle: the trimmed mean of the squared radial
// residuals around their Kasa circle (infinite when no circle fits).
struct Projection {
    double score = std::numeric_limits<double>::infinity();
    Circle circle;
};

Projection ScoreDirection(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& d,
                          std::vector<Eigen::Vector2d>& xy, std::vector<double>& residuals) {
    const Eigen::Vector3d u = AnyPerpendicular(d);
    const Eigen::Vector3d v = d.cross(u);
    xy.resize(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) xy[i] = {points[i].dot(u), points[i].dot(v)};
    Projection result;
    result.circle = KasaFit(xy);
    if (!result.circle.ok) return result;
    residuals.resize(xy.size());
    for (std::size_t i = 0; i < xy.size(); ++i) {
        const double r = std::hypot(xy[i].x() - result.circle.a, xy[i].y() - result.circle.b);
        residuals[i] = (r - result.circle.r) * (r - result.circle.r);
    }
    const std::size_t kept = std::max<std::size_t>(1, std::size_t(kKeptShare * residuals.size()));
    std::nth_element(residuals.begin(), residuals.begin() + (kept - 1), residuals.end());
    double sum = 0.0;
    for (std::size_t i = 0; i < kept; ++i) sum += residuals[i];
    result.score = sum / double(kept);
    return result;
}

std::vector<Eigen::Vector3d> EveryNth(const std::vector<Eigen::Vector3d>& points,
                                      std::size_t target) {
    const std::size_t stride = std::max<std::size_t>(1, points.size() / target);
    std::vector<Eigen::Vector3d> out;
    out.reserve(points.size() / stride + 1);
    for (std::size_t i = 0; i < points.size(); i += stride) out.push_back(points[i]);
    return out;
}

// Rotates unit vector d by `angle` toward the unit vector t (perpendicular to d).
Eigen::Vector3d Tilt(const Eigen::Vector3d& d, const Eigen::Vector3d& t, double angle) {
    return (std::cos(angle) * d + std::sin(angle) * t).normalized();
}

// Weighted linear least squares of ρ ≈ A + B cos 2θ + C sin 2θ (the walls' mid-surface with its
// ovality); residuals beyond three median deviations are dropped on the second pass.
Eigen::Vector3d FitMidSurface(const std::vector<PointFit>& fits, const std::vector<double>& rho) {
    std::vector<double> copy = rho;
    Eigen::Vector3d coeff(Median(copy), 0.0, 0.0);
    double cut = std::numeric_limits<double>::infinity();
    for (int pass = 0; pass < 2; ++pass) {
        Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
        Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
        std::vector<double> deviations;
        for (std::size_t i = 0; i < fits.size(); ++i) {
            const double c2 = fits[i].cos_theta * fits[i].cos_theta -
                              fits[i].sin_theta * fits[i].sin_theta;
            const double s2 = 2.0 * fits[i].sin_theta * fits[i].cos_theta;
            const Eigen::Vector3d row(1.0, c2, s2);
            const double e = rho[i] - coeff.dot(row);
            if (std::abs(e) > cut) continue;
            normal += row * row.transpose();
            rhs += rho[i] * row;
            deviations.push_back(std::abs(e));
        }
        coeff = normal.ldlt().solve(rhs);
        cut = 3.0 * Median(deviations);
    }
    return coeff;
}

}  // namespace

void TwoWallModel::SetDirection(const Eigen::Vector3d& d) {
    direction = d.normalized();
    Eigen::Vector3d candidate = u - u.dot(direction) * direction;
    u = candidate.norm() > 0.5 ? candidate.normalized() : AnyPerpendicular(direction);
    v = direction.cross(u);
}

double TwoWallModel::Gate() const { return std::abs(WallGap()) / 3.0; }

PointFit MeasurePoint(const TwoWallModel& model, const Eigen::Vector3d& p, int known_wall) {
    PointFit f;
    const Eigen::Vector3d q = p - model.point;
    f.axial = q.dot(model.direction);
    const Eigen::Vector3d w = q - f.axial * model.direction;
    const double rho = w.norm();
    if (rho > 0.0) {
        f.cos_theta = w.dot(model.u) / rho;
        f.sin_theta = w.dot(model.v) / rho;
    }
    const double shape = 1.0 + model.c2 * (f.cos_theta * f.cos_theta - f.sin_theta * f.sin_theta) +
                         model.s2 * 2.0 * f.sin_theta * f.cos_theta;
    f.wall = known_wall >= 0 ? known_wall
             : std::abs(rho - model.radius[0] * shape) <= std::abs(rho - model.radius[1] * shape)
                 ? 0
                 : 1;
    f.residual = rho - model.radius[f.wall] * shape;
    f.in_gate = std::abs(f.residual) <= model.Gate();
    return f;
}

FitSample TakeSample(const std::vector<FitSource>& sources, std::size_t target) {
    std::size_t total = 0;
    for (const FitSource& s : sources) total += s.points->size();
    const std::size_t stride = std::max<std::size_t>(1, total / std::max<std::size_t>(1, target));
    FitSample sample;
    sample.points.reserve(total / stride + sources.size());
    for (const FitSource& s : sources) {
        for (std::size_t i = 0; i < s.points->size(); i += stride) {
            sample.points.push_back((*s.points)[i].cast<double>() + s.shift);
            sample.walls.push_back(static_cast<std::int8_t>(s.wall));
        }
    }
    return sample;
}

TwoWallModel SearchAxis(const FitSample& sample) {
    const std::vector<Eigen::Vector3d> coarse = EveryNth(sample.points, kSearchPoints);
    const std::vector<Eigen::Vector3d> fine = EveryNth(sample.points, kPatternPoints);
    std::vector<Eigen::Vector2d> xy;
    std::vector<double> residuals;

    // A Fibonacci lattice over the hemisphere: d and -d are the same axis.
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    Eigen::Vector3d best = Eigen::Vector3d::UnitX();
    double best_score = std::numeric_limits<double>::infinity();
    for (int k = 0; k < kSearchDirections; ++k) {
        const double z = (k + 0.5) / kSearchDirections;
        const double ring = std::sqrt(1.0 - z * z);
        const Eigen::Vector3d d(ring * std::cos(golden * k), ring * std::sin(golden * k), z);
        const double score = ScoreDirection(coarse, d, xy, residuals).score;
        if (score < best_score) {
            best_score = score;
            best = d;
        }
    }

    // Pattern search: tilt toward ±u, ±v while that helps, halving the step.
    best_score = ScoreDirection(fine, best, xy, residuals).score;
    for (double step = 3.0 * kPi / 180.0; step > 0.002 * kPi / 180.0;) {
        const Eigen::Vector3d u = AnyPerpendicular(best);
        const Eigen::Vector3d v = best.cross(u);
        bool moved = false;
        for (const Eigen::Vector3d& t : {u, Eigen::Vector3d(-u), v, Eigen::Vector3d(-v)}) {
            const Eigen::Vector3d candidate = Tilt(best, t, step);
            const double score = ScoreDirection(fine, candidate, xy, residuals).score;
            if (score < best_score) {
                best_score = score;
                best = candidate;
                moved = true;
                break;
            }
        }
        if (!moved) step *= 0.5;
    }

    TwoWallModel model;
    model.u = AnyPerpendicular(best);
    model.SetDirection(best);
    // ScoreDirection measured θ from AnyPerpendicular(best), as SetDirection chose u.
    const Circle circle = ScoreDirection(fine, best, xy, residuals).circle;
    model.point = circle.a * model.u + circle.b * model.v;
    model.radius = {circle.r, circle.r};
    return model;
}

bool FindWalls(const FitSample& sample, TwoWallModel& model) {
    const bool labelled = !sample.walls.empty() && sample.walls.front() >= 0;
    std::vector<PointFit> fits(sample.points.size());
    std::vector<double> rho(sample.points.size());
    for (std::size_t i = 0; i < sample.points.size(); ++i) {
        fits[i] = MeasurePoint(model, sample.points[i], -1);
        const Eigen::Vector3d q = sample.points[i] - model.point;
        rho[i] = (q - q.dot(model.direction) * model.direction).norm();
    }
    if (labelled) {
        for (int wall = 0; wall < 2; ++wall) {
            std::vector<double> radii;
            for (std::size_t i = 0; i < rho.size(); ++i) {
                if (sample.walls[i] == wall) radii.push_back(rho[i]);
            }
            if (!radii.empty()) model.radius[wall] = Median(radii);
        }
        model.c2 = model.s2 = 0.0;
        model.sigma = {model.Gate() / 3.0, model.Gate() / 3.0};
        return model.radius[1] > model.radius[0];
    }

    const Eigen::Vector3d mid = FitMidSurface(fits, rho);
    if (!(mid.x() > 0.0)) return false;
    // Residuals from the mid-surface: the walls are two peaks at about ± half the wall gap,
    // whatever the ovality.
    const double bin = mid.x() / 2000.0;
    const int half_bins = 1000;
    std::vector<double> counts(2 * half_bins + 1, 0.0);
    for (std::size_t i = 0; i < fits.size(); ++i) {
        const double c2 =
            fits[i].cos_theta * fits[i].cos_theta - fits[i].sin_theta * fits[i].sin_theta;
        const double s2 = 2.0 * fits[i].sin_theta * fits[i].cos_theta;
        const double e = rho[i] - (mid.x() + mid.y() * c2 + mid.z() * s2);
        const long k = std::lround(e / bin) + half_bins;
        if (k >= 0 && k < long(counts.size())) counts[std::size_t(k)] += 1.0;
    }
    // Smoothed over ±3 bins, so noise does not split one wall into two peaks.
    std::vector<double> smooth(counts.size(), 0.0);
    for (std::size_t k = 0; k < counts.size(); ++k) {
        for (int j = -3; j <= 3; ++j) {
            const long m = long(k) + j;
            if (m >= 0 && m < long(counts.size())) smooth[k] += counts[std::size_t(m)];
        }
    }
    const auto first = std::max_element(smooth.begin(), smooth.end());
    const long p1 = first - smooth.begin();
    long p2 = -1;
    for (long k = 1; k + 1 < long(smooth.size()); ++k) {
        if (std::abs(k - p1) < 12 || smooth[k] < smooth[k - 1] || smooth[k] < smooth[k + 1]) continue;
        if (p2 < 0 || smooth[k] > smooth[p2]) p2 = k;
    }
    if (p2 < 0 || smooth[p2] < 0.15 * smooth[p1]) return false;
    // Two walls have empty space between them; one broad peak does not.
    const double valley = *std::min_element(smooth.begin() + std::min(p1, p2),
                                            smooth.begin() + std::max(p1, p2) + 1);
    if (valley > 0.5 * smooth[p2]) return false;
    const auto peak_offset = [&](long p) {
        double sum = 0.0, weight = 0.0;
        for (long k = std::max(0L, p - 3); k <= std::min(long(counts.size()) - 1, p + 3); ++k) {
            sum += counts[k] * (k - half_bins) * bin;
            weight += counts[k];
        }
        return sum / weight;
    };
    const double low = peak_offset(std::min(p1, p2));
    const double high = peak_offset(std::max(p1, p2));
    model.radius = {mid.x() + low, mid.x() + high};
    model.c2 = mid.y() / mid.x();
    model.s2 = mid.z() / mid.x();
    model.sigma = {model.Gate() / 3.0, model.Gate() / 3.0};
    return true;
}

void RefineModel(const FitSample& sample, TwoWallModel& model, int iterations, bool fix_axis) {
    using Vector8 = Eigen::Matrix<double, 8, 1>;
    using Matrix8 = Eigen::Matrix<double, 8, 8>;
    std::array<std::vector<double>, 2> abs_residuals;
    for (int it = 0; it < iterations; ++it) {
        Matrix8 normal = Matrix8::Zero();
        Vector8 gradient = Vector8::Zero();
        abs_residuals[0].clear();
        abs_residuals[1].clear();
        for (std::size_t i = 0; i < sample.points.size(); ++i) {
            const PointFit f = MeasurePoint(model, sample.points[i], sample.walls[i]);
            if (!f.in_gate) continue;
            const double sigma = model.sigma[f.wall] > 0.0 ? model.sigma[f.wall] : model.Gate() / 3;
            const double huber = 1.5 * sigma;
            const double e = f.residual;
            const double weight = std::abs(e) <= huber ? 1.0 : huber / std::abs(e);
            abs_residuals[f.wall].push_back(std::abs(e));
            const Eigen::Vector3d q = sample.points[i] - model.point;
            const double eu = f.cos_theta, ev = f.sin_theta;  // e_r·u, e_r·v
            const double cos2 = eu * eu - ev * ev, sin2 = 2.0 * eu * ev;
            const double shape = 1.0 + model.c2 * cos2 + model.s2 * sin2;
            const double axial = q.dot(model.direction);
            Vector8 row;
            row << -eu, -ev, -axial * eu, -axial * ev, 0.0, 0.0, -model.radius[f.wall] * cos2,
                -model.radius[f.wall] * sin2;
            row[4 + f.wall] = -shape;
            normal.selfadjointView<Eigen::Lower>().rankUpdate(row, weight);
            gradient += weight * e * row;
        }
        normal = normal.selfadjointView<Eigen::Lower>();
        const double scale = std::max(1e-300, normal.trace() / 8.0);
        for (int w = 0; w < 2; ++w) {
            if (abs_residuals[w].empty()) normal(4 + w, 4 + w) += scale;  // keep its radius
        }
        if (fix_axis) {
            for (int k = 0; k < 4; ++k) {
                normal.row(k).setZero();
                normal.col(k).setZero();
                normal(k, k) = scale;
                gradient[k] = 0.0;
            }
        }
        normal.diagonal().array() += 1e-12 * scale;
        const Vector8 step = -normal.ldlt().solve(gradient);
        if (!step.allFinite()) break;
        model.point += step[0] * model.u + step[1] * model.v;
        model.SetDirection(model.direction + step[2] * model.u + step[3] * model.v);
        model.point -= model.point.dot(model.direction) * model.direction;
        model.radius[0] += step[4];
        model.radius[1] += step[5];
        model.c2 += step[6];
        model.s2 += step[7];
        for (int w = 0; w < 2; ++w) {
            if (!abs_residuals[w].empty()) model.sigma[w] = kMadToSigma * Median(abs_residuals[w]);
        }
        const double moved = std::hypot(step[0], step[1]) +
                             std::abs(model.radius[1]) * std::hypot(step[2], step[3]);
        if (moved < 1e-9 * std::abs(model.radius[1])) break;
    }
}

namespace {

// Where the walls' axial density starts (toward -axial) or ends: the first coarse bin holding a
// quarter of the typical count, then the sub-bin edge from the fine counts beside it.
double DensityEdge(const std::vector<float>& axial, double lo, double hi, bool at_start) {
    // Coarse bins of ~50 points, so that the typical count is well measured.
    const int kCoarse = std::clamp(int(axial.size() / 50), 20, 400);
    const double coarse = (hi - lo) / kCoarse;
    if (!(coarse > 0.0)) return at_start ? lo : hi;
    std::vector<double> counts(kCoarse, 0.0);
    for (float a : axial) counts[std::min(kCoarse - 1, int((a - lo) / coarse))] += 1.0;
    std::vector<double> occupied;
    for (double c : counts) {
        if (c > 0.0) occupied.push_back(c);
    }
    const double typical = Median(occupied);
    int k = at_start ? 0 : kCoarse - 1;
    while (counts[k] < 0.25 * typical) k += at_start ? 1 : -1;
    // Fine bins of ~200 expected points over [edge - coarse, edge + 2 coarse], measured from the
    // outside inward (mirrored at the end).
    const double edge = at_start ? lo + k * coarse : lo + (k + 1) * coarse;
    const double sign = at_start ? 1.0 : -1.0;
    const double density = typical / coarse;
    const double fine = std::clamp(200.0 / density, coarse / 50.0, coarse);
    const int bins = int(std::ceil(3.0 * coarse / fine));
    std::vector<double> fine_counts(bins, 0.0);
    const double from = edge - sign * coarse;
    for (float a : axial) {
        const double t = sign * (a - from);
        if (t >= 0.0 && t < bins * fine) fine_counts[std::min(bins - 1, int(t / fine))] += 1.0;
    }
    double inside = 0.0;
    int inside_bins = 0;
    for (int j = 0; j < bins; ++j) {
        if ((j + 0.5) * fine > 2.0 * coarse) {
            inside += fine_counts[j];
            ++inside_bins;
        }
    }
    const double level = inside_bins > 0 ? inside / inside_bins : 0.0;
    if (!(level > 0.0)) return edge;
    int j = 0;
    while (j < bins && fine_counts[j] < 0.5 * level) ++j;
    if (j == bins) return edge;
    const double before = j > 0 ? fine_counts[j - 1] / level : 0.0;
    const double t = j * fine + (1.0 - std::min(1.0, fine_counts[j] / level)) * fine - before * fine;
    return from + sign * t;
}

}  // namespace

void TurnBasis(TwoWallModel& model, double angle) {
    const Eigen::Vector3d u = std::cos(angle) * model.u + std::sin(angle) * model.v;
    model.v = model.direction.cross(u);
    model.u = u;
    const double c = std::cos(2.0 * angle), s = std::sin(2.0 * angle);
    const double c2 = model.c2 * c + model.s2 * s;
    model.s2 = -model.c2 * s + model.s2 * c;
    model.c2 = c2;
}

FitDiagnostics Diagnose(const std::vector<FitSource>& sources, const TwoWallModel& model) {
    FitDiagnostics d;
    std::array<std::array<std::size_t, kSectors>, 2> sectors{};
    std::vector<float> axial;
    std::array<std::vector<std::vector<float>>, 2> sector_axial;
    sector_axial[0].resize(kEndSectors);
    sector_axial[1].resize(kEndSectors);
    double sum_squares = 0.0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const FitSource& s : sources) {
        for (const Eigen::Vector3f& p : *s.points) {
            const PointFit f = MeasurePoint(model, p.cast<double>() + s.shift, s.wall);
            ++d.points;
            if (!f.in_gate) continue;
            ++d.in_gate;
            ++d.wall_points[f.wall];
            sum_squares += f.residual * f.residual;
            double theta = std::atan2(f.sin_theta, f.cos_theta);
            if (theta < 0.0) theta += 2.0 * kPi;
            ++sectors[f.wall][std::min(kSectors - 1, int(theta / (2.0 * kPi) * kSectors))];
            // The axial edges come from points tight on their wall: debris that reached a gate
            // is spread over it, the wall is not.
            if (std::abs(f.residual) <= 4.0 * model.sigma[f.wall]) {
                axial.push_back(float(f.axial));
                sector_axial[f.wall][std::min(kEndSectors - 1,
                                              int(theta / (2.0 * kPi) * kEndSectors))]
                    .push_back(float(f.axial));
                lo = std::min(lo, f.axial);
                hi = std::max(hi, f.axial);
            }
        }
    }
    for (int w = 0; w < 2; ++w) {
        // A sector counts when it holds a fair share of the wall's points, not a stray few.
        const double needed = std::max(3.0, 0.02 * double(d.wall_points[w]) / kSectors);
        int covered = 0;
        for (std::size_t c : sectors[w]) covered += double(c) >= needed;
        d.angular_coverage[w] = double(covered) / kSectors;
    }
    d.residual_rms = d.in_gate > 0 ? std::sqrt(sum_squares / double(d.in_gate)) : 0.0;
    if (!axial.empty()) {
        d.axial_start = DensityEdge(axial, lo, hi, true);
        d.axial_end = DensityEdge(axial, lo, hi, false);
    }
    // Below this a sector's density edge is noise.
    constexpr std::size_t kSectorPoints = 500;
    for (int w = 0; w < 2; ++w) {
        d.sector_start[w].assign(kEndSectors, std::numeric_limits<double>::quiet_NaN());
        d.sector_end[w].assign(kEndSectors, std::numeric_limits<double>::quiet_NaN());
        for (int k = 0; k < kEndSectors; ++k) {
            const std::vector<float>& a = sector_axial[w][k];
            if (a.size() < kSectorPoints) continue;
            const auto [min, max] = std::minmax_element(a.begin(), a.end());
            d.sector_start[w][k] = DensityEdge(a, *min, *max, true);
            d.sector_end[w][k] = DensityEdge(a, *min, *max, false);
        }
    }
    return d;
}

double MeasureBend(const FitSample& sample, const TwoWallModel& model, double axial_start,
                   double axial_end) {
    constexpr int kSlices = 10;
    const double length = axial_end - axial_start;
    if (!(length > 0.0)) return 0.0;
    std::array<FitSample, kSlices> slices;
    for (std::size_t i = 0; i < sample.points.size(); ++i) {
        const PointFit f = MeasurePoint(model, sample.points[i], sample.walls[i]);
        if (!f.in_gate) continue;
        const int k = int((f.axial - axial_start) / length * kSlices);
        if (k < 0 || k >= kSlices) continue;
        slices[k].points.push_back(sample.points[i]);
        slices[k].walls.push_back(static_cast<std::int8_t>(f.wall));
    }
    double bend = 0.0;
    for (const FitSample& slice : slices) {
        if (slice.points.size() < 200) continue;
        TwoWallModel local = model;
        // The slice's own centre: the axis direction, radii and ovality stay the whole scan's.
        for (int it = 0; it < 3; ++it) {
            Eigen::Matrix2d normal = Eigen::Matrix2d::Zero();
            Eigen::Vector2d gradient = Eigen::Vector2d::Zero();
            for (std::size_t i = 0; i < slice.points.size(); ++i) {
                const PointFit f = MeasurePoint(local, slice.points[i], slice.walls[i]);
                if (!f.in_gate) continue;
                const double huber = 1.5 * std::max(local.sigma[f.wall], 1e-12);
                const double weight = std::abs(f.residual) <= huber ? 1.0 : huber / std::abs(f.residual);
                const Eigen::Vector2d row(-f.cos_theta, -f.sin_theta);
                normal += weight * row * row.transpose();
                gradient += weight * f.residual * row;
            }
            const Eigen::Vector2d step = -normal.ldlt().solve(gradient);
            if (!step.allFinite()) break;
            local.point += step.x() * local.u + step.y() * local.v;
        }
        bend = std::max(bend, (local.point - model.point).norm());
    }
    return bend;
}

}  // namespace pipewall::detail
