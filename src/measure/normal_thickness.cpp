#include "pipewall/measure/normal_thickness.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "core/closest_point.h"
#include "measure/detail/embree_scene.h"
#include "pipewall/error.h"

namespace pipewall {
namespace {

constexpr char kWhere[] = "measure.normal_thickness";

// Cells are this many mean edge lengths wide along x and along the arc.
constexpr double kCellEdges = 2.0;
// The grid is coarsened until it lists each triangle at most this many times on average.
constexpr double kMaxEntriesPerTriangle = 8.0;
// Slack on every cylindrical range, far above the rounding of the values it pads.
constexpr double kPad = 1e-9;

// A triangle with its bounding sphere and plane. A point's distance to the triangle is at least
// sqrt(h² + max(0, m - radius)²), h its distance to the plane and m the in-plane distance from its
// projection to the centre. Of the triangles in the cells a query visits, most fail it.
struct Facet {
    Eigen::Vector3d centre;
    double radius;
    Eigen::Vector3d normal;  ///< unit; zero for a degenerate triangle (the sphere bound remains)
    double r_lo;             ///< least radius, as CylinderRange
    Eigen::Vector3f a, b, c;
};

// Where a triangle lies in cylindrical coordinates (x, θ = atan2(z, y), r), padded by kPad.
struct CylinderRange {
    double x_lo, x_hi;
    double theta_lo, theta_hi;  ///< an arc, theta_lo in [−π, π], theta_hi − theta_lo < π
    bool all_theta;  ///< the triangle's projection on the yz plane holds (or nears) the axis
    double r_lo, r_hi;
};

// Distance from the origin to the segment ab of the yz plane.
double OriginToSegment(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const Eigen::Vector2d ab = b - a;
    const double length2 = ab.squaredNorm();
    const double t = length2 > 0.0 ? std::clamp(-a.dot(ab) / length2, 0.0, 1.0) : 0.0;
    return (a + t * ab).norm();
}

CylinderRange RangeOf(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                      const Eigen::Vector3d& c) {
    CylinderRange range;
    range.x_lo = std::min({a.x(), b.x(), c.x()}) - kPad * (1.0 + std::abs(a.x()));
    range.x_hi = std::max({a.x(), b.x(), c.x()}) + kPad * (1.0 + std::abs(a.x()));
    const Eigen::Vector2d pa(a.y(), a.z()), pb(b.y(), b.z()), pc(c.y(), c.z());
    const double r_hi = std::max({pa.norm(), pb.norm(), pc.norm()});
    range.r_hi = r_hi + kPad * (1.0 + r_hi);
    // The radius is convex, so its maximum is at a vertex; the minimum is the projection's
    // distance from the axis, 0 when the projection holds it.
    const auto cross = [](const Eigen::Vector2d& u, const Eigen::Vector2d& v) {
        return u.x() * v.y() - u.y() * v.x();
    };
    const double s_ab = cross(pa, pb), s_bc = cross(pb, pc), s_ca = cross(pc, pa);
    const bool holds_axis =
        (s_ab >= 0.0 && s_bc >= 0.0 && s_ca >= 0.0) || (s_ab <= 0.0 && s_bc <= 0.0 && s_ca <= 0.0);
    const double r_lo =
        holds_axis
            ? 0.0
            : std::min({OriginToSegment(pa, pb), OriginToSegment(pb, pc), OriginToSegment(pc, pa)});
    range.r_lo = std::max(0.0, r_lo - kPad * (1.0 + r_hi));
    // Away from the axis the projection sees the axis under less than π, between two vertices.
    range.all_theta = range.r_lo <= 1e-6 * r_hi;
    range.theta_lo = range.theta_hi = 0.0;
    if (!range.all_theta) {
        const double ta = std::atan2(a.z(), a.y());
        const double db = std::remainder(std::atan2(b.z(), b.y()) - ta, 2.0 * M_PI);
        const double dc = std::remainder(std::atan2(c.z(), c.y()) - ta, 2.0 * M_PI);
        range.theta_lo = ta + std::min({0.0, db, dc}) - kPad;
        range.theta_hi = ta + std::max({0.0, db, dc}) + kPad;
        range.all_theta = range.theta_hi - range.theta_lo >= M_PI;
    }
    return range;
}

// The outer wall's triangles bucketed over (x, θ): cell (ix, jt) lists every triangle whose
// cylindrical range meets [x0 + ix·hx, x0 + (ix + 1)·hx] × [jt·w, (jt + 1)·w] (θ wrapping), with
// the least and greatest radius of those triangles; a row (one ix) holds those of its cells.
// An axis-aligned box of a curved wall's triangle holds much space off the wall; these cells
// keep the wall's radius, which bounds the distance from a point inside the pipe tightly.
struct CylinderGrid {
    double x0 = 0.0, hx = 1.0, w = 2.0 * M_PI;
    double cos_w = 1.0, sin_w = 0.0;
    int n_x = 1, n_theta = 1;
    std::vector<Eigen::Vector2d> edge;  ///< (cos, sin) of column edge jt·w
    /// The triangles in the order of their first cell, so that a cell's lie close in memory.
    std::vector<Facet> facets;
    std::vector<std::uint32_t> start;  ///< cell c lists facets[triangles[start[c], start[c + 1])]
    std::vector<std::uint32_t> triangles;
    /// Each list entry's least radius, rounded down: the lists' bound reads it without the facet.
    std::vector<float> entry_r_lo;
    std::vector<double> r_min, r_max;  ///< per cell; +inf, −inf when empty
    std::vector<double> row_r_min, row_r_max;

    int Row(double x) const {
        return int(std::clamp(std::floor((x - x0) / hx), 0.0, double(n_x - 1)));
    }
    int Column(double theta) const { return int(std::floor(theta / w)); }  ///< unwrapped
};

Facet FacetOf(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c) {
    Facet f;
    f.a = a, f.b = b, f.c = c;
    const Eigen::Vector3d da = a.cast<double>(), db = b.cast<double>(), dc = c.cast<double>();
    f.centre = (da + db + dc) / 3.0;
    f.radius = std::sqrt(std::max({(da - f.centre).squaredNorm(), (db - f.centre).squaredNorm(),
                                   (dc - f.centre).squaredNorm()}));
    const Eigen::Vector3d normal = (db - da).cross(dc - da);
    const double length = normal.norm();
    f.normal = length > 0.0 ? Eigen::Vector3d(normal / length) : Eigen::Vector3d::Zero();
    return f;
}

// The rows and columns each triangle covers in a grid.
struct Coverage {
    std::vector<int> row_lo, row_hi, col_lo, col_count;
};

// Cells about kCellEdges mean edges wide at the mean radius (serial sums: the same grid on any
// number of threads), at most as many as triangles; a mesh that is no pipe (triangles about the
// axis or across a large part of it) coarsens the grid, halving the finer axis, until the lists
// hold at most kMaxEntriesPerTriangle entries a triangle (a 1 × 1 grid holds one each).
Coverage ShapeGrid(const TriangleMesh& mesh, const std::vector<CylinderRange>& ranges,
                   CylinderGrid& g) {
    const std::size_t n = ranges.size();
    double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min, edges = 0.0;
    double radii = 0.0;
    for (std::size_t t = 0; t < n; ++t) {
        x_min = std::min(x_min, ranges[t].x_lo);
        x_max = std::max(x_max, ranges[t].x_hi);
        const auto vertex = [&](int k) { return mesh.vertices[std::size_t(mesh.triangles[t][k])]; };
        edges += double((vertex(1) - vertex(0)).norm() + (vertex(2) - vertex(1)).norm() +
                        (vertex(0) - vertex(2)).norm());
        radii += ranges[t].r_hi;
    }
    const double cell = kCellEdges * edges / (3.0 * double(n));
    const double radius = radii / double(n);
    const double span = x_max - x_min;
    const double cap = double(n);
    g.x0 = x_min;
    g.n_x = cell > 0.0 ? int(std::clamp(std::ceil(span / cell), 1.0, cap)) : 1;
    g.n_theta = cell > 0.0 && radius > 0.0
                    ? int(std::clamp(std::ceil(2.0 * M_PI * radius / cell), 1.0, cap))
                    : 1;
    while (double(g.n_x) * g.n_theta > cap) {
        int& larger = g.n_x >= g.n_theta ? g.n_x : g.n_theta;
        larger = std::max(1, larger / 2);
    }
    Coverage cover{std::vector<int>(n), std::vector<int>(n), std::vector<int>(n),
                   std::vector<int>(n)};
    for (;;) {
        g.hx = span > 0.0 ? span / g.n_x : 1.0;
        g.w = 2.0 * M_PI / g.n_theta;
        double entries = 0.0;
        for (std::size_t t = 0; t < n; ++t) {
            const CylinderRange& range = ranges[t];
            cover.row_lo[t] = g.Row(range.x_lo);
            cover.row_hi[t] = g.Row(range.x_hi);
            if (range.all_theta) {
                cover.col_lo[t] = 0;
                cover.col_count[t] = g.n_theta;
            } else {
                cover.col_lo[t] = g.Column(range.theta_lo);
                cover.col_count[t] =
                    std::min(g.n_theta, g.Column(range.theta_hi) - cover.col_lo[t] + 1);
            }
            entries += double(cover.row_hi[t] - cover.row_lo[t] + 1) * cover.col_count[t];
        }
        if (entries <= kMaxEntriesPerTriangle * double(n) || (g.n_x == 1 && g.n_theta == 1)) break;
        int& finer = (g.hx <= g.w * radius && g.n_x > 1) || g.n_theta == 1 ? g.n_x : g.n_theta;
        finer = std::max(1, finer / 2);
    }
    return cover;
}

// Fills the grid's cell lists, each cell's radius range and each row's, from what every
// triangle covers; the triangles are stored renumbered by their first cell.
void FillCells(const TriangleMesh& mesh, const std::vector<CylinderRange>& ranges,
               const Coverage& cover, CylinderGrid& g) {
    const std::size_t n = ranges.size();
    const std::size_t cells = std::size_t(g.n_x) * g.n_theta;
    const auto cell_index = [&](int ix, int column) {
        return std::size_t(ix) * g.n_theta +
               std::size_t(((column % g.n_theta) + g.n_theta) % g.n_theta);
    };
    const auto for_each_cell = [&](std::size_t t, const auto& visit) {
        for (int ix = cover.row_lo[t]; ix <= cover.row_hi[t]; ++ix)
            for (int m = 0; m < cover.col_count[t]; ++m) visit(cell_index(ix, cover.col_lo[t] + m));
    };
    // Triangles renumbered by their first cell (a counting sort, stable).
    std::vector<std::uint32_t> order(cells + 1, 0), renumber(n);
    for (std::size_t t = 0; t < n; ++t) ++order[cell_index(cover.row_lo[t], cover.col_lo[t]) + 1];
    for (std::size_t c = 0; c < cells; ++c) order[c + 1] += order[c];
    for (std::size_t t = 0; t < n; ++t)
        renumber[t] = order[cell_index(cover.row_lo[t], cover.col_lo[t])]++;
    g.facets.resize(n);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t t) {
        const auto vertex = [&](int k) { return mesh.vertices[std::size_t(mesh.triangles[t][k])]; };
        Facet& f = g.facets[renumber[t]];
        f = FacetOf(vertex(0), vertex(1), vertex(2));
        f.r_lo = ranges[t].r_lo;
    });
    g.start.assign(cells + 1, 0);
    g.r_min.assign(cells, std::numeric_limits<double>::infinity());
    g.r_max.assign(cells, -std::numeric_limits<double>::infinity());
    for (std::size_t t = 0; t < n; ++t) {
        for_each_cell(t, [&](std::size_t c) {
            ++g.start[c + 1];
            g.r_min[c] = std::min(g.r_min[c], ranges[t].r_lo);
            g.r_max[c] = std::max(g.r_max[c], ranges[t].r_hi);
        });
    }
    for (std::size_t c = 0; c < cells; ++c) g.start[c + 1] += g.start[c];
    g.triangles.resize(g.start[cells]);
    std::vector<std::uint32_t> fill(g.start.begin(), g.start.end() - 1);
    for (std::size_t t = 0; t < n; ++t)
        for_each_cell(t, [&](std::size_t c) { g.triangles[fill[c]++] = renumber[t]; });
    // Each cell's triangles by least radius: a query leaves a cell at the first one too far out.
    tbb::parallel_for(std::size_t{0}, cells, [&](std::size_t c) {
        std::sort(g.triangles.begin() + g.start[c], g.triangles.begin() + g.start[c + 1],
                  [&](std::uint32_t s, std::uint32_t t) {
                      return g.facets[s].r_lo < g.facets[t].r_lo ||
                             (g.facets[s].r_lo == g.facets[t].r_lo && s < t);
                  });
    });
    g.entry_r_lo.resize(g.triangles.size());
    tbb::parallel_for(std::size_t{0}, g.triangles.size(), [&](std::size_t e) {
        const double r_lo = g.facets[g.triangles[e]].r_lo;
        float r = float(r_lo);
        if (double(r) > r_lo) r = std::nextafter(r, -std::numeric_limits<float>::infinity());
        g.entry_r_lo[e] = r;
    });
    g.row_r_min.assign(std::size_t(g.n_x), std::numeric_limits<double>::infinity());
    g.row_r_max.assign(std::size_t(g.n_x), -std::numeric_limits<double>::infinity());
    for (std::size_t c = 0; c < cells; ++c) {
        const std::size_t ix = c / std::size_t(g.n_theta);
        g.row_r_min[ix] = std::min(g.row_r_min[ix], g.r_min[c]);
        g.row_r_max[ix] = std::max(g.row_r_max[ix], g.r_max[c]);
    }
}

CylinderGrid BuildGrid(const TriangleMesh& mesh) {
    std::vector<CylinderRange> ranges(mesh.triangles.size());
    tbb::parallel_for(std::size_t{0}, ranges.size(), [&](std::size_t t) {
        const auto vertex = [&](int k) {
            return mesh.vertices[std::size_t(mesh.triangles[t][k])].cast<double>();
        };
        ranges[t] = RangeOf(vertex(0), vertex(1), vertex(2));
    });
    CylinderGrid g;
    const Coverage cover = ShapeGrid(mesh, ranges, g);
    FillCells(mesh, ranges, cover, g);
    g.cos_w = std::cos(g.w), g.sin_w = std::sin(g.w);
    g.edge.resize(std::size_t(g.n_theta));
    for (int jt = 0; jt < g.n_theta; ++jt)
        g.edge[std::size_t(jt)] = {std::cos(jt * g.w), std::sin(jt * g.w)};
    return g;
}

// The least squared distance from a point at radius rho (direction u) to a point at radius in
// [r_lo, r_hi] whose direction makes an angle with cosine c (sine s >= 0) with u: over r the
// minimum sits at rho·c clamped into the range.
double RadialBound2(double rho, double c, double s, double r_lo, double r_hi) {
    const double r = std::clamp(rho * c, r_lo, r_hi);
    return (r - rho * c) * (r - rho * c) + rho * rho * s * s;
}

class NearestOnWall {
   public:
    explicit NearestOnWall(const CylinderGrid& grid) : grid_(grid) {}

    // The least distance from p = (x, rho·u) (u the unit direction at angle theta in [0, 2π)) to
    // a triangle, or `reach` when none is nearer. Visits the rows outward from p's while their x
    // distance, and in each the columns outward from p's while a bound from the row's radii at the
    // column's nearest edge, stays within the best so far; a cell's triangles are tested while the
    // bound at their least radius does.
    double Distance(const Eigen::Vector3d& p, double rho, const Eigen::Vector2d& u, double theta,
                    double reach) {
        p_ = p;
        rho_ = rho;
        u_ = u;
        SetBest(reach);
        std::fill(std::begin(recent_), std::end(recent_),
                  std::numeric_limits<std::uint32_t>::max());
        const CylinderGrid& g = grid_;
        column_ = std::clamp(g.Column(theta), 0, g.n_theta - 1);  // theta in [0, 2π)
        const int row = g.Row(p.x());
        VisitRow(row, 0.0);
        bool up = true, down = true;
        for (int k = 1; up || down; ++k) {
            if (up && (up = row + k < g.n_x)) {
                const double dx = std::max(0.0, g.x0 + (row + k) * g.hx - p.x());
                if ((up = dx * dx <= limit2_)) VisitRow(row + k, dx * dx);
            }
            if (down && (down = row - k >= 0)) {
                const double dx = std::max(0.0, p.x() - (g.x0 + (row - k + 1) * g.hx));
                if ((down = dx * dx <= limit2_)) VisitRow(row - k, dx * dx);
            }
        }
        return best_;
    }

   private:
    // The grid's bounds are exact up to rounding orders of magnitude below the margin of
    // limit2_; tri_limit2_'s keeps every triangle whose distance could tie the best within
    // rounding. Both change only with the best.
    void SetBest(double best) {
        best_ = best;
        limit2_ = best * best * (1.0 + 1e-9) + 1e-12 * (1.0 + rho_ * rho_);
        tri_limit2_ = best * best * (1.0 + 1e-12);
    }

    void VisitRow(int ix, double dx2) {
        const CylinderGrid& g = grid_;
        const double row_lo = g.row_r_min[std::size_t(ix)], row_hi = g.row_r_max[std::size_t(ix)];
        if (!(row_lo <= row_hi) || dx2 + RadialBound2(rho_, 1.0, 0.0, row_lo, row_hi) > limit2_)
            return;
        const std::size_t base = std::size_t(ix) * g.n_theta;
        VisitCell(base + column_, dx2, 1.0, 0.0);
        // Columns up to half a turn either way cover the row once. Their nearest edge is at an
        // angle below π from u, so the bound grows with the offset; columns near the opposite
        // side take the angle π − w, below the distance to any of their points.
        const int right = g.n_theta / 2, left = g.n_theta - 1 - right;
        const double c_limit = -g.cos_w, s_limit = g.sin_w;
        const auto visit = [&](int column, int nearest_edge) {
            const Eigen::Vector2d& e = g.edge[std::size_t(nearest_edge)];
            double c = u_.dot(e), s = std::abs(u_.x() * e.y() - u_.y() * e.x());
            if (c < c_limit) c = c_limit, s = s_limit;
            if (dx2 + RadialBound2(rho_, c, s, row_lo, row_hi) > limit2_) return false;
            VisitCell(base + std::size_t(column), dx2, c, s);
            return true;
        };
        bool go_right = right > 0, go_left = left > 0;
        int column_right = column_, column_left = column_;
        for (int m = 1; go_right || go_left; ++m) {
            if (go_right) {
                if (++column_right == g.n_theta) column_right = 0;
                go_right = visit(column_right, column_right) && m < right;
            }
            if (go_left) {
                const int edge = column_left;
                column_left = (column_left == 0 ? g.n_theta : column_left) - 1;
                go_left = visit(column_left, edge) && m < left;
            }
        }
    }

    // (c, s): cosine and sine of the least angle between u and the cell's columns.
    void VisitCell(std::size_t cell, double dx2, double c, double s) {
        const CylinderGrid& g = grid_;
        if (dx2 + RadialBound2(rho_, c, s, g.r_min[cell], g.r_max[cell]) > limit2_) return;
        // The bound at the triangle's least radius grows along the list.
        const double foot = rho_ * c, across2 = dx2 + rho_ * rho_ * s * s;
        for (std::uint32_t e = g.start[cell], end = g.start[cell + 1]; e < end; ++e) {
            const double out = std::max(foot, double(g.entry_r_lo[e])) - foot;
            if (across2 + out * out > limit2_) break;
            VisitTriangle(g.triangles[e]);
        }
    }

    void VisitTriangle(std::uint32_t t) {
        const Facet& bound = grid_.facets[t];
        const Eigen::Vector3d pc = p_ - bound.centre;
        const double h = bound.normal.dot(pc);
        if (h * h > tri_limit2_) return;
        const double m = std::sqrt(std::max(0.0, pc.squaredNorm() - h * h)) - bound.radius;
        if (m > 0.0 && h * h + m * m > tri_limit2_) return;
        // A triangle listed in several cells the query visits passes again: its distance is known.
        for (int r = 0; r < kRecent; ++r) {
            if (recent_[r] == t) return;
        }
        recent_[next_recent_++ % kRecent] = t;
        const Eigen::Vector3d nearest = detail::ClosestPointOnTriangle(
            p_, bound.a.cast<double>(), bound.b.cast<double>(), bound.c.cast<double>());
        // A degenerate triangle may give no point (NaN): its points belong to its neighbours.
        const double d = (nearest - p_).norm();
        if (d < best_) SetBest(d);
    }

    static constexpr int kRecent = 8;
    const CylinderGrid& grid_;
    std::uint32_t recent_[kRecent];
    unsigned next_recent_ = 0;
    Eigen::Vector3d p_;
    Eigen::Vector2d u_;
    double best_ = 0.0, limit2_ = 0.0, tri_limit2_ = 0.0, rho_ = 0.0;
    int column_ = 0;
};

}  // namespace

std::vector<float> NormalThickness(const ThicknessMap& map, const TriangleMesh& outer_wall) {
    const MapGrid& g = map.grid;
    ValidateGrid(g, kWhere);
    if (map.inner_radius.size() != g.size() || map.thickness.size() != g.size()) {
        throw InputError(std::string(kWhere) +
                         ": the map needs its thickness and inner_radius layers");
    }
    detail::CheckMesh(outer_wall, kWhere, "outer_wall");
    const CylinderGrid grid = BuildGrid(outer_wall);
    std::vector<float> normal(g.size(), std::numeric_limits<float>::quiet_NaN());
    std::vector<Eigen::Vector2d> direction(std::size_t(g.n_theta));
    for (int j = 0; j < g.n_theta; ++j)
        direction[std::size_t(j)] = {std::cos(g.Theta(j)), std::sin(g.Theta(j))};
    tbb::parallel_for(tbb::blocked_range<int>(0, g.n_x), [&](const tbb::blocked_range<int>& rows) {
        NearestOnWall nearest(grid);
        for (int i = rows.begin(); i < rows.end(); ++i) {
            for (int j = 0; j < g.n_theta; ++j) {
                const std::size_t k = g.Index(i, j);
                const double radial = map.thickness[k], r_in = map.inner_radius[k];
                if (!std::isfinite(radial) || !std::isfinite(r_in)) continue;
                const Eigen::Vector2d& u = direction[std::size_t(j)];
                const Eigen::Vector3d p(g.X(i), r_in * u.x(), r_in * u.y());
                // A little beyond the radial thickness: the outer hit itself must be found.
                const double reach = radial * (1.0 + 1e-4) + 1e-3;
                // A negative radius (no real map has one) puts the point across the axis.
                const double distance =
                    r_in >= 0.0 ? nearest.Distance(p, r_in, u, g.Theta(j), reach)
                                : nearest.Distance(p, -r_in, -u,
                                                   std::fmod(g.Theta(j) + M_PI, 2.0 * M_PI), reach);
                normal[k] = static_cast<float>(std::min(distance, radial));
            }
        }
    });
    return normal;
}

}  // namespace pipewall
