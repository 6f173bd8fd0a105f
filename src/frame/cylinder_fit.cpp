#include "frame/detail/cylinder_fit.h"

#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <utility>
#include <vector>

#include "core/radix_sort.h"

namespace pipewall::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kMadToSigma = 1.4826;
constexpr int kSectors = 72;  // 5° each
// The search's point budgets: a few thousand points place a circle to a fraction of a degree;
// the pattern search that follows sharpens it on more.
constexpr std::size_t kSearchPoints = 1500;
constexpr std::size_t kPatternPoints = 10000;
constexpr int kSearchDirections = 2000;  // ~3.2° apart over the hemisphere
// Points the diagnostic pass takes (evenly): a million place every sector's ends to a few
// hundredths of a millimetre.
constexpr std::size_t kDiagnosisPoints = 1000000;
// Share of the projected points whose squared circle residuals the search averages: debris,
// sparse outliers and pits fall in the discarded tail.
constexpr double kKeptShare = 0.8;
// Length, in outer radii, of the shortest stretch of wall beyond a hole that DensityEdge walks
// on to (11 mm on a 275 mm pipe); a debris blob is shorter.
constexpr double kMinWallRun = 0.04;
// The residual spread is never taken below this share of the outer radius (float32 rounding).
constexpr double kMinSigma = 1e-5;
// A Gauss-Newton step turns the axis by at most this (radians) and moves the centre or a radius
// by at most this share of the outer radius.
constexpr double kMaxTiltStep = 0.01;
constexpr double kMaxShiftStep = 0.01;
// How far, in outer radii, a sector's own end may stray from the end's plane (0.28 mm on a 275 mm
// pipe): a ragged cut, not debris beyond it.
constexpr double kEndSlack = 0.001;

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
    // The sums of the normal equations of the rows (x, y, 1), each in point order, in registers:
    // Eigen's 3x3 temporaries went through the stack with a store-forwarding stall per point.
    double xx = 0.0, xy_sum = 0.0, x = 0.0, yy = 0.0, y = 0.0, ones = 0.0;
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (const Eigen::Vector2d& p : xy) {
        xx += p.x() * p.x();
        xy_sum += p.x() * p.y();
        x += p.x();
        yy += p.y() * p.y();
        y += p.y();
        ones += 1.0;
        const double squared = p.x() * p.x() + p.y() * p.y();
        rhs -= squared * Eigen::Vector3d(p.x(), p.y(), 1.0);
    }
    Eigen::Matrix3d normal;
    normal << xx, xy_sum, x, xy_sum, yy, y, x, y, ones;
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

// How far `points` projected along `d` are from two concentric circles (a pipe's walls): the
// radial distances around their Kasa circle are split in two by 1D 2-means, and the score is the
// trimmed mean of the squared distances to each part's mean (infinite when no circle fits). One
// circle would not do: both walls sit a half wall gap off the mid circle at the true axis, and a
// slight tilt that turns the rings into ellipses brings some points closer to it.
struct Projection {
    double score = std::numeric_limits<double>::infinity();
    Circle circle;
};

// ScoreDirection's working arrays, kept from call to call.
struct ScoreBuffers {
    std::vector<Eigen::Vector2d> xy;
    // The radial distances as bit patterns: distances are >= 0, so these order as unsigned
    // integers.
    std::vector<std::uint64_t> keys, scratch;
    std::vector<double> sum, sum_sq, squares;
};

// Fills buffers.keys with the distances of buffers.xy from `centre`; returns the bits in which
// they differ.
std::uint64_t RadialKeys(const Eigen::Vector2d& centre, ScoreBuffers& buffers) {
    const std::vector<Eigen::Vector2d>& xy = buffers.xy;
    std::vector<std::uint64_t>& keys = buffers.keys;
    keys.resize(xy.size());
    std::uint64_t all_or = 0, all_and = ~std::uint64_t{0};
    for (std::size_t i = 0; i < xy.size(); ++i) {
        const double distance = (xy[i] - centre).norm();
        std::memcpy(&keys[i], &distance, sizeof(double));
        all_or |= keys[i];
        all_and &= keys[i];
    }
    return all_or ^ all_and;
}

double Distance(std::uint64_t key) {
    double d;
    std::memcpy(&d, &key, sizeof(double));
    return d;
}

// Bits, from the highest in which the keys differ down, that SortKeys sorts by radix.
constexpr int kRadixBits = 24;

// Sorts buffers.keys ascending, `varying` the bits in which they differ: an LSD radix sort (8-bit
// digits) of their top kRadixBits varying bits, then an insertion sort, which only has to swap
// the few keys equal in those bits. It gives std::sort's sequence in 3 passes where every varying
// digit took 7 (walls' residuals differ down to their last bits). The earlier 7-pass sort took
// 75 us where std::sort took 470 on the pattern search's 10 000 residuals (issue 12).
void SortKeys(std::uint64_t varying, ScoreBuffers& buffers) {
    std::vector<std::uint64_t>& keys = buffers.keys;
    std::vector<std::uint64_t>& scratch = buffers.scratch;
    const std::size_t n = keys.size();
    scratch.resize(n);
    const int width = BitWidth(varying);
    const int low = std::max(0, width - kRadixBits);
    for (int shift = low; shift < width; shift += 8) {
        if (((varying >> shift) & 0xff) == 0) continue;
        std::array<std::size_t, 256> offset{};
        for (std::uint64_t k : keys) ++offset[(k >> shift) & 0xff];
        std::size_t next = 0;
        for (std::size_t& o : offset) next += std::exchange(o, next);
        for (std::uint64_t k : keys) scratch[offset[(k >> shift) & 0xff]++] = k;
        keys.swap(scratch);
    }
    if (low == 0) return;
    for (std::size_t i = 1; i < n; ++i) {
        const std::uint64_t key = keys[i];
        std::size_t j = i;
        for (; j > 0 && key < keys[j - 1]; --j) keys[j] = keys[j - 1];
        keys[j] = key;
    }
}

// The prefix sums of the sorted distances and of their squares, in order, accumulated in
// registers (through memory each step waited on a store).
void PrefixSums(ScoreBuffers& buffers) {
    const std::size_t n = buffers.keys.size();
    buffers.sum.resize(n + 1);
    buffers.sum_sq.resize(n + 1);
    double sum = 0.0, sum_sq = 0.0;
    buffers.sum[0] = buffers.sum_sq[0] = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
        const double r = Distance(buffers.keys[i]);
        sum += r;
        sum_sq += r * r;
        buffers.sum[i + 1] = sum;
        buffers.sum_sq[i + 1] = sum_sq;
    }
}

Projection ScoreDirection(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& d,
                          ScoreBuffers& buffers) {
    std::vector<Eigen::Vector2d>& xy = buffers.xy;
    const Eigen::Vector3d u = AnyPerpendicular(d);
    const Eigen::Vector3d v = d.cross(u);
    xy.resize(points.size());
    for (std::size_t i = 0; i < points.size(); ++i) xy[i] = {points[i].dot(u), points[i].dot(v)};
    Projection result;
    result.circle = KasaFit(xy);
    if (!result.circle.ok) return result;
    SortKeys(RadialKeys({result.circle.a, result.circle.b}, buffers), buffers);
    PrefixSums(buffers);
    const std::vector<double>& sum = buffers.sum;
    const std::vector<double>& sum_sq = buffers.sum_sq;
    const std::size_t n = xy.size();
    const auto spread = [&](std::size_t a, std::size_t b) {  // sum of squares about the mean
        const double m = double(b - a);
        return m > 0 ? sum_sq[b] - sum_sq[a] - (sum[b] - sum[a]) * (sum[b] - sum[a]) / m : 0.0;
    };
    std::size_t split = n;
    double best = spread(0, n);
    for (std::size_t k = n / 10; k + n / 10 <= n; ++k) {
        const double total = spread(0, k) + spread(k, n);
        if (total < best) {
            best = total;
            split = k;
        }
    }
    const double low = split > 0 ? sum[split] / double(split) : 0.0;
    const double high = split < n ? (sum[n] - sum[split]) / double(n - split) : low;
    std::vector<double>& squares = buffers.squares;
    squares.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double e = Distance(buffers.keys[i]) - (i < split ? low : high);
        squares[i] = e * e;
    }
    const std::size_t kept = std::max<std::size_t>(1, std::size_t(kKeptShare * n));
    std::nth_element(squares.begin(), squares.begin() + (kept - 1), squares.end());
    double total = 0.0;
    for (std::size_t i = 0; i < kept; ++i) total += squares[i];
    result.score = total / double(kept);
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

// Least squares of ρ ≈ A + B cos 2θ + C sin 2θ over the points whose ρ lies within `band` of
// `level`: one wall's radius with its ovality.
Eigen::Vector3d FitWallShape(const std::vector<PointFit>& fits, const std::vector<double>& rho,
                             double level, double band) {
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (std::size_t i = 0; i < fits.size(); ++i) {
        if (std::abs(rho[i] - level) > band) continue;
        const double c = fits[i].cos_theta, s = fits[i].sin_theta;
        const Eigen::Vector3d row(1.0, c * c - s * s, 2.0 * s * c);
        normal += row * row.transpose();
        rhs += rho[i] * row;
    }
    const Eigen::Vector3d shape = normal.ldlt().solve(rhs);
    return shape.allFinite() ? shape : Eigen::Vector3d(level, 0.0, 0.0);
}

// The highest peak of a histogram of `values` (bins of `bin`, smoothed over ±3 bins), and the two
// dominant peaks with empty space between them when there are two (`two`), as offsets.
struct Peaks {
    bool two = false;
    double main = 0.0, low = 0.0, high = 0.0;
};

Peaks FindPeaks(const std::vector<double>& values, double bin) {
    const int half_bins = 1000;
    std::vector<double> counts(2 * half_bins + 1, 0.0);
    for (double e : values) {
        const long k = std::lround(e / bin) + half_bins;
        if (k >= 0 && k < long(counts.size())) counts[std::size_t(k)] += 1.0;
    }
    std::vector<double> smooth(counts.size(), 0.0);
    for (std::size_t k = 0; k < counts.size(); ++k) {
        for (int j = -3; j <= 3; ++j) {
            const long m = long(k) + j;
            if (m >= 0 && m < long(counts.size())) smooth[k] += counts[std::size_t(m)];
        }
    }
    Peaks peaks;
    const long p1 = std::max_element(smooth.begin(), smooth.end()) - smooth.begin();
    peaks.main = double(p1 - half_bins) * bin;
    long p2 = -1;
    for (long k = 1; k + 1 < long(smooth.size()); ++k) {
        if (std::abs(k - p1) < 12 || smooth[k] < smooth[k - 1] || smooth[k] < smooth[k + 1]) continue;
        if (p2 < 0 || smooth[k] > smooth[p2]) p2 = k;
    }
    if (p2 < 0 || smooth[p2] < 0.15 * smooth[p1]) return peaks;
    // Two walls have empty space between them; one broad peak does not.
    const double valley = *std::min_element(smooth.begin() + std::min(p1, p2),
                                            smooth.begin() + std::max(p1, p2) + 1);
    if (valley > 0.5 * smooth[p2]) return peaks;
    const auto peak_offset = [&](long p) {
        double sum = 0.0, weight = 0.0;
        for (long k = std::max(0L, p - 3); k <= std::min(long(counts.size()) - 1, p + 3); ++k) {
            sum += counts[k] * (k - half_bins) * bin;
            weight += counts[k];
        }
        return sum / weight;
    };
    peaks.two = true;
    peaks.low = peak_offset(std::min(p1, p2));
    peaks.high = peak_offset(std::max(p1, p2));
    return peaks;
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
    ScoreBuffers buffers;

    // A Fibonacci lattice over the hemisphere: d and -d are the same axis.
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    const auto lattice = [&](int k) {
        const double z = (k + 0.5) / kSearchDirections;
        const double ring = std::sqrt(1.0 - z * z);
        return Eigen::Vector3d(ring * std::cos(golden * k), ring * std::sin(golden * k), z);
    };
    std::vector<double> scores(kSearchDirections);
    tbb::parallel_for(0, kSearchDirections, [&](int k) {
        thread_local ScoreBuffers local;
        scores[k] = ScoreDirection(coarse, lattice(k), local).score;
    });
    const int first = int(std::min_element(scores.begin(), scores.end()) - scores.begin());
    Eigen::Vector3d best = lattice(first);
    double best_score = scores[first];

    // Pattern search: tilt toward ±u, ±v while that helps, halving the step.
    best_score = ScoreDirection(fine, best, buffers).score;
    for (double step = 3.0 * kPi / 180.0; step > 0.002 * kPi / 180.0;) {
        const Eigen::Vector3d u = AnyPerpendicular(best);
        const Eigen::Vector3d v = best.cross(u);
        bool moved = false;
        for (const Eigen::Vector3d& t : {u, Eigen::Vector3d(-u), v, Eigen::Vector3d(-v)}) {
            const Eigen::Vector3d candidate = Tilt(best, t, step);
            const double score = ScoreDirection(fine, candidate, buffers).score;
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
    const Circle circle = ScoreDirection(fine, best, buffers).circle;
    model.point = circle.a * model.u + circle.b * model.v;
    model.radius = {circle.r, circle.r};
    return model;
}

bool FindWalls(const FitSample& sample, TwoWallModel& model) {
    const bool labelled = !sample.walls.empty() && sample.walls.front() >= 0;
    std::vector<double> rho(sample.points.size());
    for (std::size_t i = 0; i < sample.points.size(); ++i) {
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

    std::vector<double> sorted = rho;
    const double median = Median(sorted);
    if (!(median > 0.0)) return false;
    const double bin = median / 2000.0;
    std::vector<double> offsets(rho.size());
    for (std::size_t i = 0; i < rho.size(); ++i) offsets[i] = rho[i] - median;
    Eigen::Vector3d shape(median, 0.0, 0.0);
    Peaks peaks = FindPeaks(offsets, bin);
    if (!peaks.two) {
        // An ovality larger than the wall gap merges the walls' peaks: take the dominant wall's
        // shape (its points within 2 % of its radius) out and look again.
        const double level = median + peaks.main;
        // Measured only here: the points' angles are needed on this path alone.
        std::vector<PointFit> fits(sample.points.size());
        for (std::size_t i = 0; i < sample.points.size(); ++i) {
            fits[i] = MeasurePoint(model, sample.points[i], -1);
        }
        shape = FitWallShape(fits, rho, level, 0.02 * level);
        for (std::size_t i = 0; i < rho.size(); ++i) {
            const double c = fits[i].cos_theta, s = fits[i].sin_theta;
            offsets[i] = rho[i] - shape.dot(Eigen::Vector3d(1.0, c * c - s * s, 2.0 * s * c));
        }
        peaks = FindPeaks(offsets, bin);
        if (!peaks.two) return false;
    }
    model.radius = {shape.x() + peaks.low, shape.x() + peaks.high};
    model.c2 = shape.y() / shape.x();
    model.s2 = shape.z() / shape.x();
    model.sigma = {model.Gate() / 3.0, model.Gate() / 3.0};
    return true;
}

namespace {

using Vector8 = Eigen::Matrix<double, 8, 1>;
using Matrix8 = Eigen::Matrix<double, 8, 8>;

// Fixed chunks summed in order: the same result whatever the thread count.
constexpr std::size_t kRefineChunk = 8192;

// The Huber-weighted Gauss-Newton normal equations of RefineModel over some points, in the
// unknowns (centre along u, v; tilt toward u, v; inner and outer radius; c2; s2), with each
// wall's absolute residuals for its new spread. Only the lower triangle of `normal` is read.
struct NormalEquations {
    Matrix8 normal = Matrix8::Zero();
    Vector8 gradient = Vector8::Zero();
    std::array<std::vector<double>, 2> abs_residuals;

    // Keeps the residual buffers' capacity for the next iteration.
    void Clear() {
        normal.setZero();
        gradient.setZero();
        abs_residuals[0].clear();
        abs_residuals[1].clear();
    }

    void Add(const TwoWallModel& model, const Eigen::Vector3d& p, int known_wall) {
        const PointFit f = MeasurePoint(model, p, known_wall);
        if (!f.in_gate) return;
        const double sigma = model.sigma[f.wall] > 0.0 ? model.sigma[f.wall] : model.Gate() / 3;
        const double huber = 1.5 * sigma;
        const double e = f.residual;
        const double weight = std::abs(e) <= huber ? 1.0 : huber / std::abs(e);
        abs_residuals[f.wall].push_back(std::abs(e));
        const double eu = f.cos_theta, ev = f.sin_theta;  // e_r·u, e_r·v
        const double cos2 = eu * eu - ev * ev, sin2 = 2.0 * eu * ev;
        const double shape = 1.0 + model.c2 * cos2 + model.s2 * sin2;
        Vector8 row;
        row << -eu, -ev, -f.axial * eu, -f.axial * ev, 0.0, 0.0, -model.radius[f.wall] * cos2,
            -model.radius[f.wall] * sin2;
        row[4 + f.wall] = -shape;
        // Every column j gains (weight row_j) row: in the lower triangle that is rankUpdate(row,
        // weight) term for term, without its dynamic-size column maps (60 % of the refinement's
        // instructions); the upper triangle is never read.
        normal.noalias() += row * (weight * row).transpose();
        gradient += weight * e * row;
    }
};

// Refills parts[c] with chunk c of the sample's points.
void AccumulateChunks(const FitSample& sample, const TwoWallModel& model,
                      std::vector<NormalEquations>& parts) {
    tbb::parallel_for(std::size_t{0}, parts.size(), [&](std::size_t c) {
        NormalEquations& part = parts[c];
        part.Clear();
        const std::size_t end = std::min(sample.points.size(), (c + 1) * kRefineChunk);
        for (std::size_t i = c * kRefineChunk; i < end; ++i) {
            part.Add(model, sample.points[i], sample.walls[i]);
        }
    });
}

NormalEquations SumInOrder(const std::vector<NormalEquations>& parts) {
    NormalEquations total;
    for (const NormalEquations& part : parts) {
        total.normal += part.normal;
        total.gradient += part.gradient;
        for (int w = 0; w < 2; ++w) {
            total.abs_residuals[w].insert(total.abs_residuals[w].end(),
                                          part.abs_residuals[w].begin(),
                                          part.abs_residuals[w].end());
        }
    }
    return total;
}

// The Gauss-Newton step of the summed equations; not finite when they are singular.
Vector8 SolveStep(const NormalEquations& system, bool fix_axis) {
    Matrix8 normal = system.normal.selfadjointView<Eigen::Lower>();
    Vector8 gradient = system.gradient;
    const double scale = std::max(1e-300, normal.trace() / 8.0);
    for (int w = 0; w < 2; ++w) {
        if (system.abs_residuals[w].empty()) normal(4 + w, 4 + w) += scale;  // keep its radius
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
    return -normal.ldlt().solve(gradient);
}

// The search put the axis within a fraction of a degree: a longer step is the weakly determined
// tilt of a short ring running away, so the step is shortened to a trust region.
Vector8 WithinTrustRegion(const Vector8& step, double outer) {
    const double reach = std::max({std::hypot(step[2], step[3]) / kMaxTiltStep,
                                   std::hypot(step[0], step[1]) / (kMaxShiftStep * outer),
                                   std::abs(step[4]) / (kMaxShiftStep * outer),
                                   std::abs(step[5]) / (kMaxShiftStep * outer), 1.0});
    return step / reach;
}

void ApplyStep(const Vector8& step, TwoWallModel& model) {
    model.point += step[0] * model.u + step[1] * model.v;
    model.SetDirection(model.direction + step[2] * model.u + step[3] * model.v);
    model.point -= model.point.dot(model.direction) * model.direction;
    model.radius[0] += step[4];
    model.radius[1] += step[5];
    model.c2 += step[6];
    model.s2 += step[7];
}

// Each wall's sigma from the MAD of its residuals (reordered); a wall with none keeps its own.
void UpdateSpreads(std::array<std::vector<double>, 2>& abs_residuals, TwoWallModel& model) {
    for (int w = 0; w < 2; ++w) {
        // Floored: exact mesh vertices have no noise, only float32 rounding.
        if (!abs_residuals[w].empty()) {
            model.sigma[w] = std::max(kMadToSigma * Median(abs_residuals[w]),
                                      kMinSigma * std::abs(model.radius[1]));
        }
    }
}

}  // namespace

void RefineModel(const FitSample& sample, TwoWallModel& model, int iterations, bool fix_axis) {
    std::vector<NormalEquations> parts((sample.points.size() + kRefineChunk - 1) / kRefineChunk);
    for (int it = 0; it < iterations; ++it) {
        AccumulateChunks(sample, model, parts);
        NormalEquations total = SumInOrder(parts);
        const Vector8 full_step = SolveStep(total, fix_axis);
        if (!full_step.allFinite()) break;
        const Vector8 step = WithinTrustRegion(full_step, std::abs(model.radius[1]));
        ApplyStep(step, model);
        UpdateSpreads(total.abs_residuals, model);
        const double moved = std::hypot(step[0], step[1]) +
                             std::abs(model.radius[1]) * std::hypot(step[2], step[3]);
        if (moved < 1e-9 * std::abs(model.radius[1])) break;
    }
}

namespace {

// Where the walls' axial density starts (toward -axial) or ends: walking out from the middle of
// the points, the last coarse bin holding a quarter of the typical count; debris beyond an end is
// cut off by the empty gap before it, however dense it is, while wall beyond a hole goes on for
// at least `min_run`. The edge itself comes from the few points nearest to it: a few hundredths
// of a millimetre on a 2 M point scan.
double DensityEdge(const std::vector<float>& axial, double lo, double hi, bool at_start,
                   double min_run) {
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
    // The middle of the points, to a coarse bin.
    int middle_bin = 0;
    for (double below = counts[0]; below < 0.5 * double(axial.size()); below += counts[++middle_bin]) {
    }
    const int step = at_start ? -1 : 1;
    const auto dense = [&](int bin) {
        return bin >= 0 && bin < kCoarse && counts[bin] >= 0.25 * typical;
    };
    int k = middle_bin;
    for (;;) {
        while (dense(k + step)) k += step;
        // Past a sparse stretch (a hole) the wall goes on; debris is a short dense run only.
        int j = k + step;
        while (j >= 0 && j < kCoarse && !dense(j)) j += step;
        int run = 0;
        while (dense(j + run * step)) ++run;
        if (run == 0 || run * coarse < min_run) break;
        k = j + (run - 1) * step;
    }
    // The density of the two bins inside the last dense one, which the edge cannot cut.
    const auto count_at = [&](int bin) { return counts[std::clamp(bin, 0, kCoarse - 1)]; };
    const double density = 0.5 * (count_at(k - step) + count_at(k - 2 * step)) / coarse;
    if (!(density > 0.0)) return at_start ? lo + k * coarse : lo + (k + 1) * coarse;
    // The m-th point met inward from the outer side of the bin beyond the last dense one, less the
    // m - 1/2 spacings expected before it at the wall's density.
    const double sign = at_start ? 1.0 : -1.0;
    const double from = at_start ? lo + (k - 1) * coarse : lo + (k + 2) * coarse;
    constexpr int kRank = 3;
    std::vector<float> nearest;
    for (float a : axial) {
        const double t = sign * (a - from);
        if (t >= 0.0 && t < 3.0 * coarse) nearest.push_back(float(t));
    }
    if (int(nearest.size()) < kRank) return from;
    std::nth_element(nearest.begin(), nearest.begin() + (kRank - 1), nearest.end());
    const double t = std::max(0.0, nearest[kRank - 1] - (kRank - 0.5) / density);
    return from + sign * t;
}

// An end of the pipe is a plane cut (square or slanted): x_end(θ) = a + b cos θ + c sin θ, fitted
// with Tukey weights to the sectors' edges, so that a sector whose edge debris carried outward is
// an outlier. Each sector's edge is then the plane's, moved toward its own by at most `slack`.
void FitEndPlane(std::vector<double>& edges, double slack) {
    const int n = int(edges.size());
    std::vector<int> known;
    for (int k = 0; k < n; ++k) {
        if (std::isfinite(edges[k])) known.push_back(k);
    }
    if (known.size() < 6) return;
    const auto angle = [&](int k) { return (k + 0.5) * 2.0 * kPi / n; };
    std::vector<double> heights;
    for (int k : known) heights.push_back(edges[k]);
    Eigen::Vector3d plane(Median(heights), 0.0, 0.0);
    const auto at = [&](int k) {
        return plane.dot(Eigen::Vector3d(1.0, std::cos(angle(k)), std::sin(angle(k))));
    };
    double scale = 0.0;
    for (int it = 0; it < 10; ++it) {
        std::vector<double> deviations;
        for (int k : known) deviations.push_back(std::abs(edges[k] - at(k)));
        scale = std::max(1e-6 * (1.0 + std::abs(plane.x())), 1.4826 * Median(deviations));
        Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
        Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
        for (int k : known) {
            const double e = (edges[k] - at(k)) / (4.685 * scale);
            if (std::abs(e) >= 1.0) continue;
            const double w = (1.0 - e * e) * (1.0 - e * e);
            const Eigen::Vector3d row(1.0, std::cos(angle(k)), std::sin(angle(k)));
            normal += w * row * row.transpose();
            rhs += w * edges[k] * row;
        }
        const Eigen::Vector3d next = normal.ldlt().solve(rhs);
        if (!next.allFinite()) break;
        plane = next;
    }
    for (int k = 0; k < n; ++k) {
        const double fitted = at(k);
        edges[k] = std::isfinite(edges[k]) ? fitted + std::clamp(edges[k] - fitted, -slack, slack)
                                           : fitted;
    }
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

namespace {

// One chunk's share of Diagnose's pass, and then their sum.
struct DiagnosisPart {
    std::size_t points = 0, in_gate = 0;
    std::array<std::size_t, 2> wall_points{0, 0};
    std::array<std::array<std::size_t, kSectors>, 2> sectors{};
    double sum_squares = 0.0;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    std::array<std::vector<std::vector<float>>, 2> sector_axial;

    void Measure(const TwoWallModel& model, const Eigen::Vector3d& p, int known_wall) {
        const PointFit f = MeasurePoint(model, p, known_wall);
        ++points;
        if (!f.in_gate) return;
        ++in_gate;
        ++wall_points[f.wall];
        sum_squares += f.residual * f.residual;
        double theta = std::atan2(f.sin_theta, f.cos_theta);
        if (theta < 0.0) theta += 2.0 * kPi;
        ++sectors[f.wall][std::min(kSectors - 1, int(theta / (2.0 * kPi) * kSectors))];
        // The axial edges come from points tight on their wall: debris that reached a gate is
        // spread over it, the wall is not.
        if (std::abs(f.residual) <= 4.0 * model.sigma[f.wall]) {
            if (sector_axial[f.wall].empty()) sector_axial[f.wall].resize(kEndSectors);
            sector_axial[f.wall][std::min(kEndSectors - 1, int(theta / (2.0 * kPi) * kEndSectors))]
                .push_back(float(f.axial));
            lo = std::min(lo, f.axial);
            hi = std::max(hi, f.axial);
        }
    }

    // This part's sector_axial must already hold kEndSectors sectors for both walls.
    void Absorb(const DiagnosisPart& part) {
        points += part.points;
        in_gate += part.in_gate;
        sum_squares += part.sum_squares;
        lo = std::min(lo, part.lo);
        hi = std::max(hi, part.hi);
        for (int w = 0; w < 2; ++w) {
            wall_points[w] += part.wall_points[w];
            for (int k = 0; k < kSectors; ++k) sectors[w][k] += part.sectors[w][k];
            if (part.sector_axial[w].empty()) continue;
            for (int k = 0; k < kEndSectors; ++k) {
                std::vector<float>& into = sector_axial[w][k];
                into.insert(into.end(), part.sector_axial[w][k].begin(),
                            part.sector_axial[w][k].end());
            }
        }
    }
};

// Up to kDiagnosisPoints of the sources' points, taken evenly and measured in parallel chunks;
// one part per chunk, in source and point order.
std::vector<DiagnosisPart> MeasureInChunks(const std::vector<FitSource>& sources,
                                           const TwoWallModel& model) {
    constexpr std::size_t kChunk = 1 << 16;
    struct Chunk {
        const FitSource* source;
        std::size_t begin, end;
    };
    std::vector<Chunk> chunks;
    std::size_t total = 0;
    for (const FitSource& s : sources) {
        total += s.points->size();
        for (std::size_t b = 0; b < s.points->size(); b += kChunk) {
            chunks.push_back({&s, b, std::min(s.points->size(), b + kChunk)});
        }
    }
    const std::size_t stride =
        std::max<std::size_t>(1, (total + kDiagnosisPoints - 1) / kDiagnosisPoints);
    std::vector<DiagnosisPart> parts(chunks.size());
    tbb::parallel_for(std::size_t{0}, chunks.size(), [&](std::size_t c) {
        const Chunk& chunk = chunks[c];
        for (std::size_t i = chunk.begin; i < chunk.end; i += stride) {
            parts[c].Measure(model, (*chunk.source->points)[i].cast<double>() + chunk.source->shift,
                             chunk.source->wall);
        }
    });
    return parts;
}

// Merged in chunk order, so the result does not depend on the threads. Each part is released
// once it is merged.
DiagnosisPart MergeInOrder(std::vector<DiagnosisPart> parts) {
    DiagnosisPart total;
    total.sector_axial[0].resize(kEndSectors);
    total.sector_axial[1].resize(kEndSectors);
    for (DiagnosisPart& part : parts) {
        total.Absorb(part);
        part = DiagnosisPart{};
    }
    return total;
}

double AngularCoverage(const std::array<std::size_t, kSectors>& sectors, std::size_t wall_points) {
    // A sector counts when it holds a fair share of the wall's points, not a stray few.
    const double needed = std::max(3.0, 0.02 * double(wall_points) / kSectors);
    int covered = 0;
    for (std::size_t c : sectors) covered += double(c) >= needed;
    return double(covered) / kSectors;
}

struct AxialEdges {
    double start = 0.0;
    double end = 0.0;
};

// Both walls' axial extent; zero when no point was tight on a wall.
AxialEdges WallsExtent(const DiagnosisPart& total, bool meshes, double min_run) {
    // A mesh's vertices lie on rows, not at a density: its extent is theirs.
    if (meshes) return {total.lo, total.hi};
    std::vector<float> axial;
    for (int w = 0; w < 2; ++w) {
        for (const std::vector<float>& a : total.sector_axial[w]) {
            axial.insert(axial.end(), a.begin(), a.end());
        }
    }
    if (axial.empty()) return {};
    return {DensityEdge(axial, total.lo, total.hi, true, min_run),
            DensityEdge(axial, total.lo, total.hi, false, min_run)};
}

// One wall's edges per end sector (NaN where a sector is too sparse, and for meshes), each then
// pulled to its end's plane.
struct SectorEdges {
    std::vector<double> start, end;
};

SectorEdges WallSectorEdges(const std::vector<std::vector<float>>& sector_axial, bool meshes,
                            double min_run, double slack) {
    // Below this a sector's density edge is noise.
    constexpr std::size_t kSectorPoints = 500;
    SectorEdges edges;
    edges.start.assign(kEndSectors, std::numeric_limits<double>::quiet_NaN());
    edges.end.assign(kEndSectors, std::numeric_limits<double>::quiet_NaN());
    tbb::parallel_for(0, kEndSectors, [&](int k) {
        const std::vector<float>& a = sector_axial[k];
        if (meshes || a.size() < kSectorPoints) return;
        const auto [min, max] = std::minmax_element(a.begin(), a.end());
        edges.start[k] = DensityEdge(a, *min, *max, true, min_run);
        edges.end[k] = DensityEdge(a, *min, *max, false, min_run);
    });
    FitEndPlane(edges.start, slack);
    FitEndPlane(edges.end, slack);
    return edges;
}

}  // namespace

FitDiagnostics Diagnose(const std::vector<FitSource>& sources, const TwoWallModel& model) {
    const DiagnosisPart total = MergeInOrder(MeasureInChunks(sources, model));
    FitDiagnostics d;
    d.points = total.points;
    d.in_gate = total.in_gate;
    d.wall_points = total.wall_points;
    for (int w = 0; w < 2; ++w) {
        d.angular_coverage[w] = AngularCoverage(total.sectors[w], d.wall_points[w]);
    }
    d.residual_rms = d.in_gate > 0 ? std::sqrt(total.sum_squares / double(d.in_gate)) : 0.0;
    // Debris is not this long along the axis; a stretch of wall beyond a hole is.
    const double min_run = kMinWallRun * model.radius[1];
    const bool meshes = std::all_of(sources.begin(), sources.end(),
                                    [](const FitSource& s) { return s.mesh; });
    const AxialEdges extent = WallsExtent(total, meshes, min_run);
    d.axial_start = extent.start;
    d.axial_end = extent.end;
    for (int w = 0; w < 2; ++w) {
        SectorEdges edges =
            WallSectorEdges(total.sector_axial[w], meshes, min_run, kEndSlack * model.radius[1]);
        d.sector_start[w] = std::move(edges.start);
        d.sector_end[w] = std::move(edges.end);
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
    // Each slice's centre is fitted on its own, so the slices run in parallel.
    std::array<double, kSlices> shift{};
    tbb::parallel_for(0, kSlices, [&](int k) {
        const FitSample& slice = slices[k];
        if (slice.points.size() < 200) return;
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
        shift[k] = (local.point - model.point).norm();
    });
    double bend = 0.0;
    for (double s : shift) bend = std::max(bend, s);
    return bend;
}

}  // namespace pipewall::detail
