#include "pipewall/recon/sheet_filter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

#include "core/timing.h"
#include "pipewall/error.h"
#include "recon/detail/str.h"

namespace pipewall {
namespace {

using detail::Str;
constexpr double kTwoPi = 6.283185307179586476925286766559;
// More cells than this means the wall was not cropped (a far point along x); it is left alone.
constexpr std::size_t kMaxCells = 50'000'000;
// Fewest window points for a quadric (6 coefficients) and for a plane (3).
constexpr std::size_t kQuadricPoints = 15;
constexpr std::size_t kPlanePoints = 6;
// Cells this near either end of the wall judge the material side too, with this share of the
// open side's limit: loose enough for a pit reaching the end, tight for a debris blob's tail.
constexpr int kEndCells = 2;
constexpr double kEndMaterialShare = 2.0;
constexpr double kNoLimit = std::numeric_limits<double>::infinity();
// Fewest points of a cell whose densest radial layer is taken as its wall.
constexpr std::size_t kLayerPoints = 3;
// Scanner noise is never judged finer than this, mm: a robust scale of a few exact points
// would otherwise call every other point an outlier.
constexpr double kMinScale = 0.02;

// Rows of cells along x, the unit the parallel loops share out.
using Rows = tbb::blocked_range<int>;

struct Local {
    double u, v, h;  // axial and arc offsets from the cell centre, radius
};

double Median(std::vector<double>& v) {
    const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
    std::nth_element(v.begin(), mid, v.end());
    return *mid;
}

// The sheet's height over the window: a quadric (or plane) in (u, v) fitted by iteratively
// reweighted least squares with Tukey's biweight, started from `start` (a plane through the
// cells' densest radial layers) with a cut narrow enough that a cluster spread in radius beside
// the thin wall layer hardly weighs; the scale never exceeds half of `limit`.
struct Sheet {
    Eigen::Matrix<double, 6, 1> c = Eigen::Matrix<double, 6, 1>::Zero();
    double At(double u, double v) const {
        return c[0] + c[1] * u + c[2] * v + c[3] * u * u + c[4] * u * v + c[5] * v * v;
    }
};

Sheet FitSheet(const std::vector<Local>& window, const Eigen::Vector3d& start, double limit) {
    Sheet sheet;
    sheet.c.head<3>() = start;
    const int terms = window.size() >= kQuadricPoints ? 6 : 3;
    double scale = 0.5 * limit;
    std::vector<double> residuals;
    for (int iteration = 0; iteration < 4; ++iteration) {
        Eigen::Matrix<double, 6, 6> normal = Eigen::Matrix<double, 6, 6>::Zero();
        Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
        residuals.clear();
        const double cut = 4.685 * scale;  // Tukey's constant: 95 % efficiency
        for (const Local& p : window) {
            const double e = p.h - sheet.At(p.u, p.v);
            if (std::abs(e) >= cut) continue;
            residuals.push_back(std::abs(e));
            const double t = 1.0 - (e / cut) * (e / cut);
            Eigen::Matrix<double, 6, 1> row;
            row << 1.0, p.u, p.v, p.u * p.u, p.u * p.v, p.v * p.v;
            normal.selfadjointView<Eigen::Lower>().rankUpdate(row, t * t);
            rhs += t * t * p.h * row;
        }
        if (residuals.size() < kPlanePoints) break;
        normal = normal.selfadjointView<Eigen::Lower>();
        Eigen::Matrix<double, 6, 1> next = Eigen::Matrix<double, 6, 1>::Zero();
        if (terms == 6) {
            next = normal.ldlt().solve(rhs);
        } else {
            next.head<3>() = normal.topLeftCorner<3, 3>().ldlt().solve(rhs.head<3>());
        }
        if (!next.allFinite()) break;
        sheet.c = next;
        scale = std::clamp(1.4826 * Median(residuals), kMinScale, 0.5 * limit);
    }
    return sheet;
}

// The plane through the most of the window's cell layers (within `limit`), found over every
// triple of them and refitted to its inliers: a cell that a dense debris cluster took over is
// left out even beside a wall sloping into a pit, whose layers the plane follows.
Eigen::Vector3d StartPlane(const std::vector<Local>& layers, std::vector<double>& heights,
                           double limit) {
    heights.clear();
    for (const Local& l : layers) heights.push_back(l.h);
    const Eigen::Vector3d flat(Median(heights), 0.0, 0.0);
    const auto height = [](const Eigen::Vector3d& plane, const Local& l) {
        return plane[0] + plane[1] * l.u + plane[2] * l.v;
    };
    const auto inliers = [&](const Eigen::Vector3d& plane) {
        int count = 0;
        for (const Local& l : layers) count += std::abs(l.h - height(plane, l)) <= limit;
        return count;
    };
    const std::size_t n = layers.size();
    // Plain wall, the common case: the least-squares plane through all layers fits them all.
    {
        Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
        Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
        for (const Local& l : layers) {
            const Eigen::Vector3d row(1.0, l.u, l.v);
            normal += row * row.transpose();
            rhs += l.h * row;
        }
        const Eigen::Vector3d plane = normal.ldlt().solve(rhs);
        if (n >= 3 && plane.allFinite() && inliers(plane) == int(n)) return plane;
    }
    Eigen::Vector3d best = flat;
    int best_count = inliers(flat);
    for (std::size_t a = 0; a < n; ++a)
        for (std::size_t b = a + 1; b < n; ++b)
            for (std::size_t c = b + 1; c < n; ++c) {
                Eigen::Matrix3d m;
                m << 1.0, layers[a].u, layers[a].v, 1.0, layers[b].u, layers[b].v, 1.0,
                    layers[c].u, layers[c].v;
                if (std::abs(m.determinant()) < 1e-9) continue;  // collinear cells
                const Eigen::Vector3d plane =
                    m.partialPivLu().solve(Eigen::Vector3d(layers[a].h, layers[b].h, layers[c].h));
                const int count = inliers(plane);
                if (count > best_count) {
                    best_count = count;
                    best = plane;
                }
            }
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (const Local& l : layers) {
        if (std::abs(l.h - height(best, l)) > limit) continue;
        const Eigen::Vector3d row(1.0, l.u, l.v);
        normal += row * row.transpose();
        rhs += l.h * row;
    }
    if (best_count < 3) return best;
    const Eigen::Vector3d refit = normal.ldlt().solve(rhs);
    return refit.allFinite() ? refit : best;
}

// The densest radial window of width `width` among `radii` (sorted in place): its middle.
double DensestLayer(std::vector<double>& radii, double width) {
    std::sort(radii.begin(), radii.end());
    std::size_t best_count = 0;
    double layer = radii.front();
    for (std::size_t a = 0, z = 0; a < radii.size(); ++a) {
        while (z < radii.size() && radii[z] - radii[a] <= width) ++z;
        if (z - a > best_count) {
            best_count = z - a;
            layer = 0.5 * (radii[a] + radii[z - 1]);
        }
    }
    return layer;
}

// The wall's points seen from the axis.
struct Polar {
    std::vector<double> x, theta, radius;
};

Polar ToPolar(const PointCloud& wall_points) {
    const std::size_t n = wall_points.size();
    Polar polar{std::vector<double>(n), std::vector<double>(n), std::vector<double>(n)};
    for (std::size_t i = 0; i < n; ++i) {
        const Eigen::Vector3f& p = wall_points.points[i];
        polar.x[i] = p.x();
        polar.radius[i] = std::hypot(double(p.y()), double(p.z()));
        polar.theta[i] = std::atan2(double(p.z()), double(p.y()));
        if (polar.theta[i] < 0.0) polar.theta[i] += kTwoPi;
    }
    return polar;
}

// The mean spacing of the points spread evenly over the wall's area, times `cell_spacing`: the
// cells' edge, mm. The central 98 % of x measure the wall's length, so a few far points do not.
double CellEdge(const std::vector<double>& x, double r_nominal, double cell_spacing) {
    const std::size_t n = x.size();
    std::vector<double> sorted = x;
    const std::size_t q1 = n / 100, q99 = n - 1 - n / 100;
    std::nth_element(sorted.begin(), sorted.begin() + q1, sorted.end());
    const double x_q1 = sorted[q1];
    std::nth_element(sorted.begin(), sorted.begin() + q99, sorted.end());
    const double x_q99 = sorted[q99];
    const double area = kTwoPi * r_nominal * std::max(x_q99 - x_q1, 1e-9) / 0.98;
    return std::max(cell_spacing * std::sqrt(area / double(n)), 1e-3);
}

// An (x, arc length) grid of square cells over the wall; the arc wraps, x does not.
struct CellGrid {
    double x_lo = 0.0;
    double cell = 0.0;  // edge, mm
    double r_nominal = 0.0;
    int nx = 0;
    int ns = 0;
    double dtheta = 0.0;

    std::size_t Cells() const { return std::size_t(nx) * ns; }
    std::size_t Index(int ix, int is) const { return std::size_t(ix) * ns + is; }
};

// Nothing when the grid would exceed kMaxCells.
std::optional<CellGrid> MakeCellGrid(const std::vector<double>& x, double r_nominal, double cell) {
    CellGrid grid;
    grid.x_lo = *std::min_element(x.begin(), x.end());
    const double x_hi = *std::max_element(x.begin(), x.end());
    grid.cell = cell;
    grid.r_nominal = r_nominal;
    grid.ns = std::max(3, int(kTwoPi * r_nominal / cell));
    const double nx_real = std::floor((x_hi - grid.x_lo) / cell) + 1.0;
    if (!(nx_real * grid.ns <= double(kMaxCells))) return std::nullopt;
    grid.nx = int(nx_real);
    grid.dtheta = kTwoPi / grid.ns;
    return grid;
}

// The points sorted by cell, in input order within a cell: cell c holds
// order[begin[c]] .. order[begin[c + 1] - 1].
struct CellBuckets {
    std::vector<std::uint32_t> begin;
    std::vector<std::uint32_t> order;
};

CellBuckets BucketByCell(const Polar& polar, const CellGrid& grid) {
    const std::size_t n = polar.x.size();
    std::vector<std::uint32_t> cell_of(n);
    CellBuckets buckets;
    std::vector<std::uint32_t>& count = buckets.begin;
    count.assign(grid.Cells() + 1, 0);
    for (std::size_t i = 0; i < n; ++i) {
        const int ix = std::min(grid.nx - 1, int((polar.x[i] - grid.x_lo) / grid.cell));
        const int is = std::min(grid.ns - 1, int(polar.theta[i] / grid.dtheta));
        cell_of[i] = std::uint32_t(ix) * std::uint32_t(grid.ns) + std::uint32_t(is);
        ++count[cell_of[i] + 1];
    }
    for (std::size_t c = 1; c < count.size(); ++c) count[c] += count[c - 1];
    buckets.order.resize(n);
    std::vector<std::uint32_t> next(count.begin(), count.end() - 1);
    for (std::size_t i = 0; i < n; ++i) buckets.order[next[cell_of[i]]++] = std::uint32_t(i);
    return buckets;
}

// Each cell's densest radial layer: the wall where the cell holds enough of its points; NaN
// elsewhere.
std::vector<double> CellLayers(const std::vector<double>& radius, const CellGrid& grid,
                               const CellBuckets& buckets, double width) {
    const std::vector<std::uint32_t>& count = buckets.begin;
    std::vector<double> layer(grid.Cells(), std::numeric_limits<double>::quiet_NaN());
    tbb::parallel_for(Rows(0, grid.nx), [&](const Rows& rows) {
        std::vector<double> radii;
        for (int ix = rows.begin(); ix != rows.end(); ++ix) {
            for (int is = 0; is < grid.ns; ++is) {
                const std::size_t c = grid.Index(ix, is);
                if (count[c + 1] - count[c] < kLayerPoints) continue;
                radii.clear();
                for (std::uint32_t k = count[c]; k < count[c + 1]; ++k)
                    radii.push_back(radius[buckets.order[k]]);
                layer[c] = DensestLayer(radii, width);
            }
        }
    });
    return layer;
}

// Judges each cell's points against the sheet of the 3 x 3 cells around it.
class SheetJudge {
   public:
    // Buffers one thread reuses from cell to cell.
    struct Scratch {
        std::vector<Local> window;
        std::vector<Local> layers;
        std::vector<double> heights;
    };

    SheetJudge(const Polar& polar, const CellGrid& grid, const CellBuckets& buckets,
               const std::vector<double>& layer, double open_side, double limit)
        : polar_(polar),
          grid_(grid),
          buckets_(buckets),
          layer_(layer),
          open_side_(open_side),
          limit_(limit) {}

    // Flags the points of cell (ix, is) that lie off the sheet in `off_sheet`.
    void JudgeCell(int ix, int is, Scratch& scratch, std::vector<char>& off_sheet) const {
        const std::vector<std::uint32_t>& count = buckets_.begin;
        const std::vector<std::uint32_t>& order = buckets_.order;
        const std::size_t centre = grid_.Index(ix, is);
        if (count[centre] == count[centre + 1]) return;
        const double xc = grid_.x_lo + (ix + 0.5) * grid_.cell;
        // Debris beyond an end reaches into the wall's material there, which nothing else can:
        // a cell this close to an end is judged on both sides.
        const bool at_end = ix < kEndCells || ix >= grid_.nx - kEndCells;
        const double tc = (is + 0.5) * grid_.dtheta;
        std::vector<Local>& layers = scratch.layers;
        layers.clear();
        ForWindow(ix, is, [&](int jx, int dj, std::size_t c) {
            if (!std::isnan(layer_[c])) {
                layers.push_back(
                    {(jx - ix) * grid_.cell, grid_.r_nominal * dj * grid_.dtheta, layer_[c]});
            }
        });
        if (layers.empty()) return;  // too few points to judge: kept
        const double material_limit = at_end ? kEndMaterialShare * limit_ : kNoLimit;
        // Most cells are plain wall: every point near the plane through the cells' layers.
        const Eigen::Vector3d start = StartPlane(layers, scratch.heights, limit_);
        bool suspect = false;
        for (std::uint32_t k = count[centre]; k < count[centre + 1] && !suspect; ++k) {
            const Local p = LocalAt(order[k], xc, tc);
            const double e = p.h - (start[0] + start[1] * p.u + start[2] * p.v);
            suspect = open_side_ * e > 0.5 * limit_ || -open_side_ * e > 0.5 * material_limit;
        }
        if (!suspect) return;
        std::vector<Local>& window = scratch.window;
        window.clear();
        ForWindow(ix, is, [&](int, int, std::size_t c) {
            for (std::uint32_t k = count[c]; k < count[c + 1]; ++k) {
                window.push_back(LocalAt(order[k], xc, tc));
            }
        });
        if (window.size() < kPlanePoints) return;  // kept
        const Sheet sheet = FitSheet(window, start, limit_);
        for (std::uint32_t k = count[centre]; k < count[centre + 1]; ++k) {
            const Local p = LocalAt(order[k], xc, tc);
            const double e = p.h - sheet.At(p.u, p.v);
            if (open_side_ * e > limit_ || -open_side_ * e > material_limit)
                off_sheet[order[k]] = 1;
        }
    }

   private:
    // Calls visit(jx, dj, cell) for the 3 x 3 cells around (ix, is), dj the arc offset in cells.
    template <class Visit>
    void ForWindow(int ix, int is, const Visit& visit) const {
        const int nx = grid_.nx, ns = grid_.ns;
        for (int jx = std::max(0, ix - 1); jx <= std::min(nx - 1, ix + 1); ++jx) {
            for (int dj = -1; dj <= 1; ++dj) {
                if (ns < 3 && dj != 0) continue;
                visit(jx, dj, std::size_t(jx) * ns + (is + dj + ns) % ns);
            }
        }
    }

    // Point i relative to the cell centre (xc, tc).
    Local LocalAt(std::uint32_t i, double xc, double tc) const {
        double dt = polar_.theta[i] - tc;
        dt -= kTwoPi * std::round(dt / kTwoPi);
        return Local{polar_.x[i] - xc, grid_.r_nominal * dt, polar_.radius[i]};
    }

    const Polar& polar_;
    const CellGrid& grid_;
    const CellBuckets& buckets_;
    const std::vector<double>& layer_;
    const double open_side_;
    const double limit_;
};

std::vector<char> FindOffSheet(const SheetJudge& judge, const CellGrid& grid, std::size_t n) {
    std::vector<char> off_sheet(n, 0);
    tbb::parallel_for(Rows(0, grid.nx), [&](const Rows& rows) {
        SheetJudge::Scratch scratch;
        for (int ix = rows.begin(); ix != rows.end(); ++ix) {
            for (int is = 0; is < grid.ns; ++is) judge.JudgeCell(ix, is, scratch, off_sheet);
        }
    });
    return off_sheet;
}

// Drops the flagged points, normals in step; returns how many are left.
std::size_t KeepOnSheet(PointCloud& wall_points, const std::vector<char>& off_sheet) {
    const bool normals = wall_points.has_normals();
    std::size_t kept = 0;
    for (std::size_t i = 0; i < off_sheet.size(); ++i) {
        if (off_sheet[i]) continue;
        wall_points.points[kept] = wall_points.points[i];
        if (normals) wall_points.normals[kept] = wall_points.normals[i];
        ++kept;
    }
    wall_points.points.resize(kept);
    if (normals) wall_points.normals.resize(kept);
    return kept;
}

}  // namespace

void SheetFilterParams::Validate() const {
    if (!(max_distance > 0.0) || !std::isfinite(max_distance)) {
        throw ConfigError("reconstruction.sheet.max_distance: must be > 0 mm, got " +
                          Str(max_distance));
    }
    if (!(cell_spacing >= 1.0) || !std::isfinite(cell_spacing)) {
        throw ConfigError("reconstruction.sheet.cell_spacing: must be >= 1, got " +
                          Str(cell_spacing));
    }
}

SheetFilterReport RemoveOffSheetPoints(PointCloud& wall_points, Wall wall,
                                       const SheetFilterParams& params) {
    params.Validate();
    if (wall == Wall::kUnknown) {
        throw ConfigError("reconstruction.sheet: needs the inner or the outer wall, got unknown");
    }
    // The open side: debris hovers in the bore or outside the pipe, pits go into the material.
    const double open_side = wall == Wall::kInner ? -1.0 : 1.0;
    const auto start = std::chrono::steady_clock::now();
    SheetFilterReport report;
    const std::size_t n = wall_points.size();
    report.points = n;
    if (!params.enabled || n < kPlanePoints) return report;

    const Polar polar = ToPolar(wall_points);
    std::vector<double> radii = polar.radius;
    const double r_nominal = Median(radii);
    const double cell = CellEdge(polar.x, r_nominal, params.cell_spacing);
    report.cell_size = cell;
    const std::optional<CellGrid> grid = MakeCellGrid(polar.x, r_nominal, cell);
    if (!grid) return report;

    const CellBuckets buckets = BucketByCell(polar, *grid);
    const std::vector<double> layer = CellLayers(polar.radius, *grid, buckets, params.max_distance);
    const SheetJudge judge(polar, *grid, buckets, layer, open_side, params.max_distance);
    const std::vector<char> off_sheet = FindOffSheet(judge, *grid, n);
    report.removed = n - KeepOnSheet(wall_points, off_sheet);
    report.seconds = detail::SecondsSince(start);
    return report;
}

}  // namespace pipewall
