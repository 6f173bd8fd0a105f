#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <random>

#include "pipewall/error.h"
#include "pipewall/synth/synth_pipe.h"
#include "synth/detail/synth_internal.h"

namespace pipewall {
namespace {

// Fixed chunk size: the chunk index, not the thread, seeds each generator.
constexpr std::int64_t kChunkPoints = 1 << 16;
// Sparse outliers come from the pipe's bounds padded by this much, mm.
constexpr double kSparsePadding = 10.0;

// Max of |d/ds of d(1 − s²/h²)³| is (6/√5)(16/25)·d/h at s = h/√5.
constexpr double kBumpSlope = 1.71741;

// Upper bound of the area element J = √(r²(1 + r_x²) + r_θ²) over one wall, for rejection
// sampling. With r = B·O (B = R_nom ± P, O = 1 + ε cos 2θ), r·r_x = B·O²·P_x and
// r_θ = ±R_nom·O·P_s − 2εB sin 2θ (P_s the arc-length derivative), and |∇P| <= the steepest pit
// slope, so J² <= r_max² + (B_max·O_max²·slope + 2|ε|·B_max)².
double BoundAreaElement(const PipeModel& model, Wall wall) {
    double max_depth = 0.0, max_slope = 0.0;
    for (const SynthPit& pit : model.pits()) {
        if (pit.wall != wall) continue;
        max_depth = std::max(max_depth, pit.depth);
        max_slope = std::max(max_slope, kBumpSlope * pit.depth / (0.5 * pit.width));
    }
    const double eps = std::abs(model.ovality());
    const double oval = 1.0 + eps;
    const double base = model.NominalRadius(wall) + (wall == Wall::kInner ? max_depth : 0.0);
    const double r = base * oval;
    const double tangential = base * oval * oval * max_slope + 2.0 * eps * base;
    return 1.0001 * std::sqrt(r * r + tangential * tangential);
}

struct ChunkPoints {
    std::vector<Eigen::Vector3f> outer;
    std::vector<Eigen::Vector3f> inner;
};

ChunkPoints SampleChunk(const PipeModel& model, const DensityField& density, double noise,
                        std::uint64_t seed, std::uint32_t chunk, std::int64_t count,
                        double outer_bound, double inner_bound) {
    std::mt19937_64 rng = detail::MakeRandomStream(seed, detail::kWallChunkStream, chunk);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::normal_distribution<double> gauss(0.0, 1.0);
    const double p_outer = outer_bound / (outer_bound + inner_bound);
    const double length = model.length();
    ChunkPoints out;
    out.outer.reserve(static_cast<std::size_t>(count * p_outer * 1.1));
    out.inner.reserve(static_cast<std::size_t>(count * (1.0 - p_outer) * 1.1));
    std::int64_t accepted = 0;
    while (accepted < count) {
        const Wall wall = unit(rng) < p_outer ? Wall::kOuter : Wall::kInner;
        const double x = length * unit(rng);
        const double theta = 2.0 * M_PI * unit(rng);
        const double u = unit(rng);
        const double bound = (wall == Wall::kOuter ? outer_bound : inner_bound) * density.ratio();
        const Eigen::Vector3d g = model.RadiusAndGradient(wall, x, theta);
        const double area_element = std::sqrt(g[0] * g[0] * (1.0 + g[1] * g[1]) + g[2] * g[2]);
        assert(area_element * density.ratio() <= bound);
        // Cheap test first: reject on the area element alone before evaluating the density.
        if (u * bound >= area_element * density.ratio()) continue;
        if (u * bound >= area_element * density(x, theta)) continue;
        if (model.InHole(x, theta, wall)) continue;
        const double c = std::cos(theta), s = std::sin(theta);
        Eigen::Vector3d p(x, g[0] * c, g[0] * s);
        if (noise > 0.0) {
            const Eigen::Vector3d along_x(1.0, g[1] * c, g[1] * s);
            const Eigen::Vector3d along_theta(0.0, g[2] * c - g[0] * s, g[2] * s + g[0] * c);
            p += noise * gauss(rng) * along_theta.cross(along_x).normalized();
        }
        (wall == Wall::kOuter ? out.outer : out.inner).push_back(p.cast<float>());
        ++accepted;
    }
    return out;
}

std::vector<SynthCluster> DrawClusters(const PipeModel& model, const SynthParams& params) {
    std::mt19937_64 rng = detail::MakeRandomStream(params.seed, detail::kClusterStream);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    const auto uniform = [&](double a, double b) { return a + (b - a) * unit(rng); };
    const double length = model.length();
    std::vector<SynthCluster> clusters;
    for (int k = 0; k < params.end_outlier_clusters; ++k) {
        SynthCluster cluster;
        cluster.kind = static_cast<ClusterKind>(k % 3);
        const bool at_start = unit(rng) < 0.5;
        const double theta = uniform(0.0, 2.0 * M_PI);
        double x = 0.0, r = 0.0;
        switch (cluster.kind) {
            case ClusterKind::kBeyondEnd:
                x = at_start
                        ? -uniform(params.cluster_end_distance_min, params.cluster_end_distance_max)
                        : length + uniform(params.cluster_end_distance_min,
                                           params.cluster_end_distance_max);
                r = uniform(model.NominalRadius(Wall::kInner), model.NominalRadius(Wall::kOuter));
                break;
            case ClusterKind::kOffOuterWall:
                x = at_start ? uniform(1.0, 10.0) : length - uniform(1.0, 10.0);
                r = model.OuterRadius(x, theta) +
                    uniform(params.cluster_wall_distance_min, params.cluster_wall_distance_max);
                break;
            case ClusterKind::kOffInnerWall:
                x = at_start ? uniform(1.0, 10.0) : length - uniform(1.0, 10.0);
                r = model.InnerRadius(x, theta) -
                    uniform(params.cluster_wall_distance_min, params.cluster_wall_distance_max);
                break;
        }
        cluster.centre = {x, r * std::cos(theta), r * std::sin(theta)};
        cluster.sigma = uniform(params.cluster_sigma_min, params.cluster_sigma_max);
        cluster.count = std::uniform_int_distribution<std::int64_t>(params.cluster_points_min,
                                                                    params.cluster_points_max)(rng);
        clusters.push_back(cluster);
    }
    return clusters;
}

}  // namespace

SynthScan SampleScan(const PipeModel& model, const DensityField& density,
                     const SynthParams& params) {
    params.Validate();
    SynthScan scan;
    scan.clusters = DrawClusters(model, params);
    for (const SynthCluster& c : scan.clusters) scan.cluster_points += c.count;
    scan.sparse_points = std::llround(params.sparse_outliers * static_cast<double>(params.points));
    const std::int64_t wall_points = params.points - scan.cluster_points - scan.sparse_points;
    if (wall_points < 1) {
        throw ConfigError("synth: points must exceed the outliers (" +
                          detail::ToText(scan.cluster_points + scan.sparse_points) + "), got " +
                          detail::ToText(params.points));
    }

    const double outer_bound = BoundAreaElement(model, Wall::kOuter);
    const double inner_bound = BoundAreaElement(model, Wall::kInner);
    const std::int64_t chunk_count = (wall_points + kChunkPoints - 1) / kChunkPoints;
    std::vector<ChunkPoints> chunks(static_cast<std::size_t>(chunk_count));
    tbb::parallel_for(
        tbb::blocked_range<std::int64_t>(0, chunk_count, 1),
        [&](const tbb::blocked_range<std::int64_t>& range) {
            for (std::int64_t c = range.begin(); c != range.end(); ++c) {
                const std::int64_t n = std::min(kChunkPoints, wall_points - c * kChunkPoints);
                chunks[c] = SampleChunk(model, density, params.noise, params.seed,
                                        static_cast<std::uint32_t>(c), n, outer_bound, inner_bound);
            }
        });

    std::vector<Eigen::Vector3f>& points = scan.cloud.points;
    points.reserve(static_cast<std::size_t>(params.points));
    for (const ChunkPoints& c : chunks) points.insert(points.end(), c.outer.begin(), c.outer.end());
    scan.outer_points = static_cast<std::int64_t>(points.size());
    for (const ChunkPoints& c : chunks) points.insert(points.end(), c.inner.begin(), c.inner.end());
    scan.inner_points = static_cast<std::int64_t>(points.size()) - scan.outer_points;
    chunks.clear();

    std::mt19937_64 cluster_rng =
        detail::MakeRandomStream(params.seed, detail::kClusterStream, /*index=*/1);
    std::normal_distribution<double> gauss(0.0, 1.0);
    for (const SynthCluster& c : scan.clusters) {
        for (std::int64_t k = 0; k < c.count; ++k) {
            const Eigen::Vector3d offset(gauss(cluster_rng), gauss(cluster_rng),
                                         gauss(cluster_rng));
            points.push_back((c.centre + c.sigma * offset).cast<float>());
        }
    }

    const double r_max = model.NominalRadius(Wall::kOuter) * (1.0 + std::abs(model.ovality()));
    scan.sparse_box.min =
        Eigen::Vector3d(-kSparsePadding, -r_max - kSparsePadding, -r_max - kSparsePadding)
            .cast<float>();
    scan.sparse_box.max = Eigen::Vector3d(model.length() + kSparsePadding, r_max + kSparsePadding,
                                          r_max + kSparsePadding)
                              .cast<float>();
    std::mt19937_64 sparse_rng = detail::MakeRandomStream(params.seed, detail::kSparseStream);
    std::uniform_real_distribution<float> unit(0.0f, 1.0f);
    const Eigen::Vector3f extent = scan.sparse_box.max - scan.sparse_box.min;
    for (std::int64_t k = 0; k < scan.sparse_points; ++k) {
        const Eigen::Vector3f u(unit(sparse_rng), unit(sparse_rng), unit(sparse_rng));
        points.push_back(scan.sparse_box.min + u.cwiseProduct(extent));
    }
    return scan;
}

}  // namespace pipewall
