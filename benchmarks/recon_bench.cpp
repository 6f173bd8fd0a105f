// RIMLS field, wall normals and wall classification on a synthetic Ø 550 mm pipe wall
// (1 mm jittered lattice, 0.05 mm noise). BM_Rimls_Evaluate reads as RIMLS evaluations/s.

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "pipewall/recon/normals.h"
#include "pipewall/recon/rimls.h"
#include "pipewall/recon/wall_points.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

// One cylinder wall of radius r, x in [0, length], exact outward (or inward) normals.
void AddWall(pipewall::PointCloud& cloud, double r, double length, double spacing, bool outward,
             std::mt19937& rng) {
    std::uniform_real_distribution<double> jitter(-0.5, 0.5);
    std::normal_distribution<double> noise(0.0, 0.05);
    const int rows = static_cast<int>(length / spacing),
              cols = static_cast<int>(2 * kPi * r / spacing);
    for (int i = 0; i <= rows; ++i)
        for (int j = 0; j < cols; ++j) {
            const double t = (j + jitter(rng)) * 2 * kPi / cols, x = (i + jitter(rng)) * spacing;
            const double rr = r + noise(rng);
            cloud.points.emplace_back(float(x), float(rr * std::cos(t)), float(rr * std::sin(t)));
            const float s = outward ? 1.0f : -1.0f;
            cloud.normals.emplace_back(0.0f, s * float(std::cos(t)), s * float(std::sin(t)));
        }
}

pipewall::PointCloud OuterWall(double length) {
    std::mt19937 rng(1);
    pipewall::PointCloud cloud;
    AddWall(cloud, 275.0, length, 1.0, true, rng);
    return cloud;
}

// Queries spread through the band |d| < 1 mm, the corners marching cubes evaluates.
std::vector<Eigen::Vector3d> BandQueries(std::size_t n, double length) {
    std::mt19937 rng(2);
    std::uniform_real_distribution<double> ux(5.0, length - 5.0), ut(0.0, 2 * kPi), ud(-1.0, 1.0);
    std::vector<Eigen::Vector3d> q(n);
    for (auto& p : q) {
        const double t = ut(rng), r = 275.0 + ud(rng);
        p = {ux(rng), r * std::cos(t), r * std::sin(t)};
    }
    return q;
}

void BM_Rimls_Build(benchmark::State& state) {
    const pipewall::PointCloud cloud = OuterWall(double(state.range(0)));
    for (auto _ : state) {
        pipewall::RimlsField field(cloud);
        benchmark::DoNotOptimize(field.mean_h());
    }
    state.SetItemsProcessed(state.iterations() * int64_t(cloud.size()));
}
BENCHMARK(BM_Rimls_Build)->Arg(100)->Unit(benchmark::kMillisecond);

void BM_Rimls_Evaluate(benchmark::State& state) {
    const double length = double(state.range(0));
    const pipewall::RimlsField field(OuterWall(length));
    const auto queries = BandQueries(1 << 16, length);
    std::size_t k = 0;
    double f;
    Eigen::Vector3d g;
    field.Evaluate(queries[0], f, &g);  // warm-up
    for (auto _ : state) {
        benchmark::DoNotOptimize(field.Evaluate(queries[k], f, &g));
        k = (k + 1) & (queries.size() - 1);
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Rimls_Evaluate)->Arg(100)->Arg(1000);

// Band corners of a 0.5 mm lattice visited patch by patch, as a block-wise extractor visits them:
// consecutive queries share most of their samples, which then sit in cache.
void BM_Rimls_EvaluateCoherent(benchmark::State& state) {
    const double length = double(state.range(0));
    const pipewall::RimlsField field(OuterWall(length));
    std::vector<Eigen::Vector3d> queries;
    for (int it = 0; it < 256; ++it)
        for (int ix = 0; ix < 32; ++ix)
            for (int ir = -2; ir <= 2; ++ir) {
                const double t = 0.5 * it / 275.0, r = 275.0 + 0.5 * ir;
                queries.emplace_back(10.0 + 0.5 * ix, r * std::cos(t), r * std::sin(t));
            }
    double neighbors = 0.0, passes = 0.0;
    for (const auto& q : queries) {
        pipewall::RimlsEvaluation e;
        if (field.EvaluateDetailed(q, e)) neighbors += e.neighbors, passes += e.iterations;
    }
    state.counters["neighbors"] = neighbors / double(queries.size());
    state.counters["passes"] = passes / double(queries.size());
    std::size_t k = 0;
    double f;
    Eigen::Vector3d g;
    for (auto _ : state) {
        benchmark::DoNotOptimize(field.Evaluate(queries[k], f, &g));
        if (++k == queries.size()) k = 0;
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Rimls_EvaluateCoherent)->Arg(1000);

void BM_Rimls_Project(benchmark::State& state) {
    const pipewall::RimlsField field(OuterWall(100.0));
    const auto queries = BandQueries(1 << 14, 100.0);
    std::size_t k = 0;
    for (auto _ : state) {
        Eigen::Vector3d p = queries[k];
        benchmark::DoNotOptimize(field.Project(p, nullptr));
        k = (k + 1) & (queries.size() - 1);
    }
    state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Rimls_Project);

void BM_Normals_Estimate(benchmark::State& state) {
    const pipewall::PointCloud cloud = OuterWall(double(state.range(0)));
    for (auto _ : state) {
        pipewall::PointCloud copy = cloud;
        benchmark::DoNotOptimize(
            pipewall::EstimateWallNormals(copy, pipewall::Wall::kOuter).flipped);
    }
    state.SetItemsProcessed(state.iterations() * int64_t(cloud.size()));
}
BENCHMARK(BM_Normals_Estimate)->Arg(100)->Unit(benchmark::kMillisecond);

void BM_Walls_Classify(benchmark::State& state) {
    std::mt19937 rng(3);
    pipewall::PointCloud cloud;
    AddWall(cloud, 263.0, double(state.range(0)), 1.0, false, rng);
    AddWall(cloud, 275.0, double(state.range(0)), 1.0, true, rng);
    for (auto _ : state) benchmark::DoNotOptimize(pipewall::ClassifyWallPoints(cloud).inner_count);
    state.SetItemsProcessed(state.iterations() * int64_t(cloud.size()));
}
BENCHMARK(BM_Walls_Classify)->Arg(100)->Unit(benchmark::kMillisecond);

}  // namespace
