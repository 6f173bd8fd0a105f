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
#include <utility>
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

void CheckWallMesh(const TriangleMesh& mesh) {
    if (mesh.empty()) throw InputError(Str(kWhere, ": the wall mesh has no triangles, got 0"));
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
        if (!mesh.vertices[v].allFinite())
            throw InputError(Str(kWhere, ": wall mesh vertex ", v, " must be finite"));
}

// The mesh's vertices in lattice coordinates: w, the continuous row, and θ about the x axis.
struct FlatVertices {
    std::vector<double> w, theta;
};

FlatVertices FlattenVertices(const TriangleMesh& mesh, const Lattice& lattice) {
    const std::size_t n_vertices = mesh.vertices.size();
    FlatVertices flat;
    flat.w.resize(n_vertices);
    flat.theta.resize(n_vertices);
    for (std::size_t v = 0; v < n_vertices; ++v) {
        const Eigen::Vector3f& p = mesh.vertices[v];
        flat.w[v] = p.x() / lattice.spacing - 0.25 - double(lattice.first_row);
        flat.theta[v] = std::atan2(double{p.z()}, double{p.y()});
    }
    return flat;
}

// What became of the claimed nodes (seeds), for the report.
struct SeedCounts {
    std::size_t seeds = 0, uncovered = 0, failures = 0, refined = 0;

    SeedCounts& operator+=(const SeedCounts& other) {
        seeds += other.seeds;
        uncovered += other.uncovered;
        failures += other.failures;
        refined += other.refined;
        return *this;
    }
};

// One claimed node's wall point and normal, or why it has none. `refined` also counts a seed
// whose full projection then failed.
struct NodeSample {
    enum class Fate { kOnWall, kUncovered, kFailed } fate = Fate::kOnWall;
    bool refined = false;
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
};

struct SampledRow {
    PointCloud points;
    SeedCounts counts;
};

// Turns claimed lattice nodes into wall points: the seed where the node falls on its claiming
// triangle, kept as it is without a field and moved onto the field's zero set with one.
class NodeSampler {
   public:
    NodeSampler(const TriangleMesh& mesh, const RimlsField* field, const Lattice& lattice,
                const FlatVertices& flat, double max_distance)
        : mesh_(mesh),
          field_(field),
          lattice_(lattice),
          flat_(flat),
          inv_dtheta_(1.0 / lattice.dtheta),
          max_distance_(max_distance) {}

    // claims[row × columns + column] as ClaimNodes made them.
    SampledRow SampleRow(std::int64_t k, const std::atomic<std::uint64_t>* claims) const {
        SampledRow row;
        for (std::int64_t l = 0; l < lattice_.columns; ++l) {
            const std::uint64_t claim =
                claims[k * lattice_.columns + l].load(std::memory_order_relaxed);
            if (claim == kNoOwner) continue;
            ++row.counts.seeds;
            const NodeSample node = SampleNode(k, l, TriangleOf(claim));
            row.counts.refined += node.refined;
            if (node.fate == NodeSample::Fate::kUncovered) {
                ++row.counts.uncovered;
                continue;
            }
            if (node.fate == NodeSample::Fate::kFailed) {
                ++row.counts.failures;
                continue;
            }
            row.points.points.push_back(node.point.cast<float>());
            row.points.normals.push_back(node.normal.cast<float>());
        }
        return row;
    }

   private:
    NodeSample SampleNode(std::int64_t k, std::int64_t l, int t) const {
        const FlatTriangle tri(mesh_, t, flat_.w, flat_.theta, inv_dtheta_);
        // The claim may have come from the column one turn away: unwrap l onto the triangle's
        // columns.
        double column = double(l);
        const double u_mid = (tri.u[0] + tri.u[1] + tri.u[2]) / 3.0;
        column +=
            double(lattice_.columns) * std::round((u_mid - column) / double(lattice_.columns));
        double b[3];
        tri.Weights(double(k), column, b);
        const Eigen::Vector3i& idx = mesh_.triangles[t];
        Eigen::Vector3d seed = Eigen::Vector3d::Zero();
        for (int c = 0; c < 3; ++c) seed += b[c] * mesh_.vertices[idx[c]].cast<double>();
        if (field_) return ProjectOntoField(seed);
        NodeSample node;
        node.point = seed;
        const Eigen::Vector3d a = mesh_.vertices[idx[0]].cast<double>();
        node.normal = (mesh_.vertices[idx[1]].cast<double>() - a)
                          .cross(mesh_.vertices[idx[2]].cast<double>() - a)
                          .normalized();
        return node;
    }

    NodeSample ProjectOntoField(const Eigen::Vector3d& seed) const {
        NodeSample node;
        RimlsEvaluation e;
        if (!field_->EvaluateDetailed(seed, e) || !(e.gradient.squaredNorm() > 0.0)) {
            node.fate = NodeSample::Fate::kFailed;
            return node;
        }
        if (e.nearest_sample_h > max_distance_) {
            node.fate = NodeSample::Fate::kUncovered;
            return node;
        }
        // Newton step, capped at the local h as the field's own projection caps it.
        Eigen::Vector3d delta = (e.value / e.gradient.squaredNorm()) * e.gradient;
        if (delta.norm() > e.local_h) delta *= e.local_h / delta.norm();
        const Eigen::Vector3d stepped = seed - delta;
        node.normal = e.gradient.normalized();
        if (std::abs(e.value) <= kOneStepShare * e.local_h) {
            node.point = stepped;
            return node;
        }
        node.refined = true;
        Eigen::Vector3d projected = stepped;
        if (!field_->Project(projected, &node.normal) ||
            (projected - seed).norm() > 2.0 * e.local_h) {
            node.fate = NodeSample::Fate::kFailed;
            return node;
        }
        node.point = projected;
        return node;
    }

    const TriangleMesh& mesh_;
    const RimlsField* field_;
    const Lattice& lattice_;
    const FlatVertices& flat_;
    double inv_dtheta_;
    double max_distance_;
};

// The rows' points and normals in row order; each row is released once it is copied.
PointCloud ConcatenateRows(std::vector<PointCloud> rows) {
    std::size_t total = 0;
    for (const PointCloud& row : rows) total += row.size();
    PointCloud all;
    all.points.reserve(total);
    all.normals.reserve(total);
    for (PointCloud& row : rows) {
        all.points.insert(all.points.end(), row.points.begin(), row.points.end());
        all.normals.insert(all.normals.end(), row.normals.begin(), row.normals.end());
        row = PointCloud{};
    }
    return all;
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
    CheckWallMesh(wall_mesh);

    UpsampledWall out;
    UpsamplingReport& report = out.report;
    report.points_in = field ? field->size() : wall_mesh.vertices.size();
    const Lattice lattice = MakeLattice(wall_mesh, field, params, report);
    report.spacing = lattice.spacing;
    report.dtheta_deg = lattice.dtheta * 180.0 / M_PI;
    report.lattice_nodes = static_cast<std::size_t>(lattice.rows * lattice.columns);

    const FlatVertices flat = FlattenVertices(wall_mesh, lattice);
    const auto claims = ClaimNodes(wall_mesh, lattice, layer, flat.w, flat.theta);
    const NodeSampler sampler(wall_mesh, field, lattice, flat, params.max_sample_distance);

    // Row by row into per-row buffers, concatenated in row order: the output does not depend on
    // the schedule.
    std::vector<PointCloud> row_points(static_cast<std::size_t>(lattice.rows));
    std::atomic<std::size_t> seeds{0}, uncovered{0}, failures{0}, refined{0};
    std::mutex progress_mutex;
    std::int64_t rows_done = 0;
    tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, lattice.rows, 1), [&](const auto& r) {
        SeedCounts counted;
        for (std::int64_t k = r.begin(); k != r.end(); ++k) {
            SampledRow row = sampler.SampleRow(k, claims.get());
            row_points[static_cast<std::size_t>(k)] = std::move(row.points);
            counted += row.counts;
            if (progress) {
                std::lock_guard<std::mutex> lock(progress_mutex);
                progress(double(++rows_done) / double(lattice.rows));
            }
        }
        seeds += counted.seeds;
        uncovered += counted.uncovered;
        failures += counted.failures;
        refined += counted.refined;
    });
    out.points = ConcatenateRows(std::move(row_points));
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
