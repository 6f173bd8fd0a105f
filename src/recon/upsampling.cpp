#include "pipewall/recon/upsampling.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/timing.h"
#include "pipewall/error.h"
#include "recon/detail/str.h"

namespace pipewall {
namespace {

using detail::Str;

constexpr const char* kWhere = "upsampling";
constexpr double kTwoPi = 2.0 * M_PI;
constexpr std::uint64_t kNoOwner = ~std::uint64_t{0};
// A seed within this share of h of the zero set after one Newton step is on it: the step's own
// error is of the order of (offset)² × curvature, far below the scan noise. Seeds farther off
// (where a mesh vertex kept its grid position) get the field's full projection.
constexpr double kOneStepShare = 0.02;
// A fifth of the finest scanner resolution (the paper's EXAscan: 0.05 mm); below it a spacing is a
// typo, refused at once rather than after the reconstruction by max_points.
constexpr double kMinSpacing = 0.01;
constexpr int kMaxGridResolution = 100000;
// A triangle spanning more than this in θ cannot be a piece of a wall around the axis.
constexpr double kMaxTriangleTheta = M_PI / 4.0;

void Require(bool ok, const char* key, const char* what, double got) {
    if (!ok) throw ConfigError(Str(kWhere, ".", key, ": ", what, ", got ", got));
}

// Angle difference wrapped into (−π, π].
double WrapAngle(double a) {
    a = std::fmod(a, kTwoPi);
    if (a > M_PI) a -= kTwoPi;
    if (a <= -M_PI) a += kTwoPi;
    return a;
}

struct Lattice {
    double spacing = 0.0;
    double dtheta = 0.0;
    std::int64_t first_row = 0;  // row k sits at x = (k + 1/4)·spacing
    std::int64_t rows = 0;
    std::int64_t columns = 0;
};

// Area of the triangles whose centroid lies in [x_lo, x_hi]: the mesh runs about a support radius
// past the scan's ends, where the lattice does not go.
double MeshArea(const TriangleMesh& mesh, double x_lo, double x_hi) {
    double area = 0.0;
    for (const Eigen::Vector3i& t : mesh.triangles) {
        const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
        const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
        const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
        const double x = (a.x() + b.x() + c.x()) / 3.0;
        if (x >= x_lo && x <= x_hi) area += 0.5 * (b - a).cross(c - a).norm();
    }
    return area;
}

Lattice MakeLattice(const TriangleMesh& mesh, const RimlsField* field,
                    const UpsamplingParams& params, UpsamplingReport& report) {
    const Aabb box = BoundsOf(mesh.vertices);
    const Aabb& extent = field ? field->sample_bounds() : box;
    double radius_sum = 0.0;
    for (const Eigen::Vector3f& v : mesh.vertices) radius_sum += std::hypot(double{v.y()}, v.z());
    const double mean_radius = radius_sum / static_cast<double>(mesh.vertices.size());
    const double side = (box.max - box.min).cast<double>().maxCoeff();
    if (!(mean_radius > 1e-3 * side))
        throw InputError(Str(kWhere, ": the wall mesh must lie around the x axis, got a mean ",
                             "distance from it of ", mean_radius, " mm"));

    const double x_lo = std::isnan(params.x_min) ? double(extent.min.x()) : params.x_min;
    const double x_hi = std::isnan(params.x_max) ? double(extent.max.x()) : params.x_max;
    Lattice lattice;
    if (params.grid_resolution > 0) {
        lattice.spacing = side / params.grid_resolution;
        report.spacing_from = "grid_resolution";
    } else if (!std::isnan(params.spacing)) {
        lattice.spacing = params.spacing;
        report.spacing_from = "spacing";
    } else {
        lattice.spacing =
            std::sqrt(MeshArea(mesh, x_lo, x_hi) / (params.factor * double(report.points_in)));
        report.spacing_from = "factor";
    }
    const double s = lattice.spacing;
    const double first = std::ceil(x_lo / s - 0.25), last = std::floor(x_hi / s - 0.25);
    const double rows = std::max(0.0, last - first + 1.0);
    const double columns = std::max(8.0, std::round(kTwoPi * mean_radius / s));
    const double nodes = rows * columns;
    if (!(s > 0.0) || !std::isfinite(nodes) || nodes > double(params.max_points)) {
        throw ConfigError(Str(kWhere, ".", report.spacing_from, ": a lattice spacing of ", s,
                              " mm makes ", nodes, " points on a wall of radius ", mean_radius,
                              " mm over x [", x_lo, ", ", x_hi, "], more than ", kWhere,
                              ".max_points = ", params.max_points, "; got ", report.spacing_from,
                              " = ",
                              params.grid_resolution > 0
                                  ? double(params.grid_resolution)
                                  : (std::isnan(params.spacing) ? params.factor : params.spacing)));
    }
    lattice.first_row = static_cast<std::int64_t>(first);
    lattice.rows = static_cast<std::int64_t>(rows);
    lattice.columns = static_cast<std::int64_t>(columns);
    lattice.dtheta = kTwoPi / double(lattice.columns);
    return lattice;
}

// A triangle in lattice coordinates (w = row, u = column, both continuous) with its edge
// functions, so that the same barycentric weights come out wherever they are computed.
struct FlatTriangle {
    double w[3], u[3];
    double inv_area2 = 0.0;
    bool usable = false;

    FlatTriangle(const TriangleMesh& mesh, int t, const std::vector<double>& vertex_w,
                 const std::vector<double>& vertex_theta, double inv_dtheta) {
        const Eigen::Vector3i& tri = mesh.triangles[t];
        const double theta0 = vertex_theta[tri[0]];
        double lo = 0.0, hi = 0.0;
        for (int c = 0; c < 3; ++c) {
            const double dtheta = c == 0 ? 0.0 : WrapAngle(vertex_theta[tri[c]] - theta0);
            lo = std::min(lo, dtheta);
            hi = std::max(hi, dtheta);
            w[c] = vertex_w[tri[c]];
            u[c] = (theta0 + dtheta) * inv_dtheta - 0.25;
        }
        const double area2 = (w[1] - w[0]) * (u[2] - u[0]) - (u[1] - u[0]) * (w[2] - w[0]);
        usable = hi - lo <= kMaxTriangleTheta && std::abs(area2) > 1e-12;
        if (usable) inv_area2 = 1.0 / area2;
    }

    // Barycentric weights of node (k, l); all >= 0 (up to rounding) inside.
    void Weights(double k, double l, double b[3]) const {
        b[0] = ((w[1] - k) * (u[2] - l) - (u[1] - l) * (w[2] - k)) * inv_area2;
        b[1] = ((w[2] - k) * (u[0] - l) - (u[2] - l) * (w[0] - k)) * inv_area2;
        b[2] = 1.0 - b[0] - b[1];
    }
};

constexpr double kInsideTolerance = 1e-9;

// A node's claim: the key orders the triangles over it so that the smallest wins, radius first
// (float bits of a positive number order like the number; flipped for the outermost layer), then
// the triangle index, so the winner does not depend on the schedule.
std::uint64_t ClaimKey(double radius, int triangle, RadialLayer layer) {
    std::uint32_t bits;
    const float r = static_cast<float>(radius);
    std::memcpy(&bits, &r, sizeof bits);
    if (layer == RadialLayer::kOutermost) bits = ~bits;
    return (std::uint64_t{bits} << 32) | static_cast<std::uint32_t>(triangle);
}

int TriangleOf(std::uint64_t key) { return static_cast<int>(key & 0xffffffffu); }

// claims[row × columns + column] = the winning ClaimKey of the triangles over the node.
std::unique_ptr<std::atomic<std::uint64_t>[]> ClaimNodes(const TriangleMesh& mesh,
                                                         const Lattice& lattice, RadialLayer layer,
                                                         const std::vector<double>& vertex_w,
                                                         const std::vector<double>& vertex_theta) {
    const std::size_t nodes = static_cast<std::size_t>(lattice.rows * lattice.columns);
    auto claims = std::make_unique<std::atomic<std::uint64_t>[]>(nodes);
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, nodes, 1 << 16),
                      [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t n = r.begin(); n != r.end(); ++n)
                              claims[n].store(kNoOwner, std::memory_order_relaxed);
                      });
    const double inv_dtheta = 1.0 / lattice.dtheta;
    const std::int64_t columns = lattice.columns;
    tbb::parallel_for(
        tbb::blocked_range<int>(0, static_cast<int>(mesh.triangles.size()), 1024),
        [&](const tbb::blocked_range<int>& r) {
            for (int t = r.begin(); t != r.end(); ++t) {
                const FlatTriangle tri(mesh, t, vertex_w, vertex_theta, inv_dtheta);
                if (!tri.usable) continue;
                double radius[3];
                for (int c = 0; c < 3; ++c) {
                    const Eigen::Vector3f& v = mesh.vertices[mesh.triangles[t][c]];
                    radius[c] = std::hypot(double{v.y()}, double{v.z()});
                }
                const auto [w_lo, w_hi] = std::minmax({tri.w[0], tri.w[1], tri.w[2]});
                const auto [u_lo, u_hi] = std::minmax({tri.u[0], tri.u[1], tri.u[2]});
                const auto k0 = std::max<std::int64_t>(0, std::int64_t(std::ceil(w_lo)));
                const auto k1 =
                    std::min<std::int64_t>(lattice.rows - 1, std::int64_t(std::floor(w_hi)));
                const auto l0 = std::int64_t(std::ceil(u_lo)), l1 = std::int64_t(std::floor(u_hi));
                for (std::int64_t k = k0; k <= k1; ++k)
                    for (std::int64_t l = l0; l <= l1; ++l) {
                        double b[3];
                        tri.Weights(double(k), double(l), b);
                        if (b[0] < -kInsideTolerance || b[1] < -kInsideTolerance ||
                            b[2] < -kInsideTolerance)
                            continue;
                        const std::uint64_t key = ClaimKey(
                            b[0] * radius[0] + b[1] * radius[1] + b[2] * radius[2], t, layer);
                        const std::int64_t column = ((l % columns) + columns) % columns;
                        std::atomic<std::uint64_t>& slot = claims[k * columns + column];
                        std::uint64_t current = slot.load(std::memory_order_relaxed);
                        while (key < current && !slot.compare_exchange_weak(current, key)) {
                        }
                    }
            }
        });
    return claims;
}

}  // namespace

void UpsamplingParams::Validate() const {
    Require(std::isnan(spacing) || (spacing >= kMinSpacing && std::isfinite(spacing)), "spacing",
            "must be >= 0.01 mm or null (derived)", spacing);
    Require(grid_resolution >= 0 && grid_resolution <= kMaxGridResolution, "grid_resolution",
            "must be in [0, 100000]", grid_resolution);
    Require(factor > 0.0 && std::isfinite(factor), "factor", "must be > 0", factor);
    Require(max_sample_distance > 0.0 && std::isfinite(max_sample_distance), "max_sample_distance",
            "must be > 0", max_sample_distance);
    Require(max_points >= 1, "max_points", "must be >= 1", double(max_points));
    Require(std::isnan(x_min) || std::isfinite(x_min), "x_min", "must be finite or NaN", x_min);
    Require(std::isnan(x_max) || std::isfinite(x_max), "x_max", "must be finite or NaN", x_max);
}

UpsampledWall UpsampleWall(const TriangleMesh& wall_mesh, const RimlsField* field,
                           RadialLayer layer, const UpsamplingParams& params,
                           const UpsamplingProgress& progress) {
    params.Validate();
    const auto t_start = std::chrono::steady_clock::now();
    if (wall_mesh.empty()) throw InputError(Str(kWhere, ": the wall mesh has no triangles, got 0"));
    for (std::size_t v = 0; v < wall_mesh.vertices.size(); ++v)
        if (!wall_mesh.vertices[v].allFinite())
            throw InputError(Str(kWhere, ": wall mesh vertex ", v, " must be finite"));

    UpsampledWall out;
    UpsamplingReport& report = out.report;
    report.points_in = field ? field->size() : wall_mesh.vertices.size();
    const Lattice lattice = MakeLattice(wall_mesh, field, params, report);
    report.spacing = lattice.spacing;
    report.dtheta_deg = lattice.dtheta * 180.0 / M_PI;
    report.lattice_nodes = static_cast<std::size_t>(lattice.rows * lattice.columns);

    const std::size_t n_vertices = wall_mesh.vertices.size();
    std::vector<double> vertex_w(n_vertices), vertex_theta(n_vertices);
    for (std::size_t v = 0; v < n_vertices; ++v) {
        const Eigen::Vector3f& p = wall_mesh.vertices[v];
        vertex_w[v] = p.x() / lattice.spacing - 0.25 - double(lattice.first_row);
        vertex_theta[v] = std::atan2(double{p.z()}, double{p.y()});
    }
    const auto claims = ClaimNodes(wall_mesh, lattice, layer, vertex_w, vertex_theta);

    // Row by row into per-row buffers, concatenated in row order: the output does not depend on
    // the schedule.
    std::vector<PointCloud> row_points(static_cast<std::size_t>(lattice.rows));
    std::atomic<std::size_t> seeds{0}, uncovered{0}, failures{0}, refined{0};
    std::mutex progress_mutex;
    std::int64_t rows_done = 0;
    const double inv_dtheta = 1.0 / lattice.dtheta;
    const double max_distance = params.max_sample_distance;
    tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, lattice.rows, 1), [&](const auto& r) {
        std::size_t n_seeds = 0, n_uncovered = 0, n_failures = 0, n_refined = 0;
        for (std::int64_t k = r.begin(); k != r.end(); ++k) {
            PointCloud& cloud = row_points[static_cast<std::size_t>(k)];
            for (std::int64_t l = 0; l < lattice.columns; ++l) {
                const std::uint64_t claim =
                    claims[k * lattice.columns + l].load(std::memory_order_relaxed);
                if (claim == kNoOwner) continue;
                ++n_seeds;
                const int t = TriangleOf(claim);
                const FlatTriangle tri(wall_mesh, t, vertex_w, vertex_theta, inv_dtheta);
                // The claim may have come from the column one turn away: unwrap l onto the
                // triangle's columns.
                double column = double(l);
                const double u_mid = (tri.u[0] + tri.u[1] + tri.u[2]) / 3.0;
                column += double(lattice.columns) *
                          std::round((u_mid - column) / double(lattice.columns));
                double b[3];
                tri.Weights(double(k), column, b);
                const Eigen::Vector3i& idx = wall_mesh.triangles[t];
                Eigen::Vector3d seed = Eigen::Vector3d::Zero();
                for (int c = 0; c < 3; ++c)
                    seed += b[c] * wall_mesh.vertices[idx[c]].cast<double>();
                Eigen::Vector3d normal;
                if (!field) {
                    const Eigen::Vector3d a = wall_mesh.vertices[idx[0]].cast<double>();
                    normal = (wall_mesh.vertices[idx[1]].cast<double>() - a)
                                 .cross(wall_mesh.vertices[idx[2]].cast<double>() - a)
                                 .normalized();
                } else {
                    RimlsEvaluation e;
                    if (!field->EvaluateDetailed(seed, e) || !(e.gradient.squaredNorm() > 0.0)) {
                        ++n_failures;
                        continue;
                    }
                    if (e.nearest_sample_h > max_distance) {
                        ++n_uncovered;
                        continue;
                    }
                    // Newton step, capped at the local h as the field's own projection caps it.
                    Eigen::Vector3d delta = (e.value / e.gradient.squaredNorm()) * e.gradient;
                    if (delta.norm() > e.local_h) delta *= e.local_h / delta.norm();
                    const Eigen::Vector3d stepped = seed - delta;
                    normal = e.gradient.normalized();
                    if (std::abs(e.value) <= kOneStepShare * e.local_h) {
                        seed = stepped;
                    } else {
                        ++n_refined;
                        Eigen::Vector3d projected = stepped;
                        if (!field->Project(projected, &normal) ||
                            (projected - seed).norm() > 2.0 * e.local_h) {
                            ++n_failures;
                            continue;
                        }
                        seed = projected;
                    }
                }
                cloud.points.push_back(seed.cast<float>());
                cloud.normals.push_back(normal.cast<float>());
            }
            if (progress) {
                std::lock_guard<std::mutex> lock(progress_mutex);
                progress(double(++rows_done) / double(lattice.rows));
            }
        }
        seeds += n_seeds;
        uncovered += n_uncovered;
        failures += n_failures;
        refined += n_refined;
    });
    std::size_t total = 0;
    for (const PointCloud& row : row_points) total += row.size();
    out.points.points.reserve(total);
    out.points.normals.reserve(total);
    for (PointCloud& row : row_points) {
        out.points.points.insert(out.points.points.end(), row.points.begin(), row.points.end());
        out.points.normals.insert(out.points.normals.end(), row.normals.begin(), row.normals.end());
        row = PointCloud{};
    }
    report.seeds = seeds;
    report.uncovered = uncovered;
    report.projection_failures = failures;
    report.refined = refined;
    report.points_out = out.points.size();
    report.seconds = detail::SecondsSince(t_start);
    return out;
}

std::array<UpsampledWall, 2> UpsampleMeshWalls(const TriangleMesh& inner, const TriangleMesh& outer,
                                               const TriangleMesh& both,
                                               const UpsamplingParams& params) {
    if (!both.empty()) {
        return {UpsampleWall(both, nullptr, RadialLayer::kInnermost, params),
                UpsampleWall(both, nullptr, RadialLayer::kOutermost, params)};
    }
    return {UpsampleWall(inner, nullptr, MaterialSide(Wall::kInner), params),
            UpsampleWall(outer, nullptr, MaterialSide(Wall::kOuter), params)};
}

}  // namespace pipewall
