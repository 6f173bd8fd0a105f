// The paper's octree ray caster on a synthetic Ø 550 mm pipe (12 mm wall, both walls scanned,
// 0.5 mm jittered lattice, about 1 M points). Arg = voxel resolution in tenths of a mm; rays follow
// the paper's Nyquist pattern for that voxel size (NyquistGridForVoxel). BM_Raycast_Octree reads
// as rays/s, BM_Raycast_OctreeBuild as points/s.

#include <benchmark/benchmark.h>

#include <cmath>
#include <random>

#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/octree/octree_ray_caster.h"
#include "pipewall/synth/synth_pipe.h"

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kLength = 74.0;
constexpr double kMeshDx = 1.0;
constexpr double kMeshDthetaDeg = 0.2;

void AddWall(pipewall::PointCloud& cloud, double r, double spacing, std::mt19937& rng) {
    std::uniform_real_distribution<double> jitter(-0.5, 0.5);
    const int rows = static_cast<int>(kLength / spacing);
    const int cols = static_cast<int>(2 * kPi * r / spacing);
    for (int i = 0; i <= rows; ++i) {
        for (int j = 0; j < cols; ++j) {
            const double t = (j + jitter(rng)) * 2 * kPi / cols, x = (i + jitter(rng)) * spacing;
            cloud.points.emplace_back(float(x), float(r * std::cos(t)), float(r * std::sin(t)));
        }
    }
}

const pipewall::PointCloud& PipeCloud() {
    static const pipewall::PointCloud cloud = [] {
        std::mt19937 rng(1);
        pipewall::PointCloud c;
        AddWall(c, 263.0, 0.5, rng);
        AddWall(c, 275.0, 0.5, rng);
        return c;
    }();
    return cloud;
}

pipewall::OctreeParams ParamsFor(const benchmark::State& state) {
    pipewall::OctreeParams params;
    params.voxel_resolution = double(state.range(0)) / 10.0;
    return params;
}

void BM_Raycast_OctreeBuild(benchmark::State& state) {
    const pipewall::PointCloud& cloud = PipeCloud();
    for (auto _ : state) {
        pipewall::OctreeRayCaster caster(cloud, ParamsFor(state));
        benchmark::DoNotOptimize(caster.leaf_count());
    }
    state.SetItemsProcessed(state.iterations() * int64_t(cloud.size()));
}
BENCHMARK(BM_Raycast_OctreeBuild)->Arg(10)->Arg(20)->Unit(benchmark::kMillisecond);

void BM_Raycast_Octree(benchmark::State& state) {
    const pipewall::OctreeRayCaster caster(PipeCloud(), ParamsFor(state));
    const pipewall::MapGrid grid =
        pipewall::NyquistGridForVoxel(5.0, kLength - 5.0, caster.params().voxel_resolution, 275.0);
    const pipewall::OctreeStats warm =
        pipewall::ComputeOctreeStats(caster, caster.CastRadial(grid));
    for (auto _ : state) {
        benchmark::DoNotOptimize(caster.CastRadial(grid).data());
    }
    state.SetItemsProcessed(state.iterations() * int64_t(grid.size()));
    state.counters["points"] = double(PipeCloud().size());
    state.counters["leaves"] = double(warm.leaf_count);
    state.counters["voxel2"] = double(warm.voxel2_count) / double(warm.rays);
    state.counters["zero"] = double(warm.zero_count) / double(warm.rays);
}
// Real time: the rays run on TBB workers whose CPU time the main thread does not see.
BENCHMARK(BM_Raycast_Octree)->Arg(6)->Arg(8)->Arg(12)->Arg(20)->Arg(30)->UseRealTime()->Unit(benchmark::kMillisecond);

// The exact caster on the same two walls and the same ray pattern as BM_Raycast_Octree for that
// Arg, so the two rays/s figures of one run compare directly. The walls are tessellated as
// pipewall reconstructs such a scan (marching-cubes cells of 2 × its 0.5 mm spacing: 1 mm rows,
// 0.2° ≈ 0.96 mm columns), steps the rays' 0.5 and 1 mm do not share, so rays cross triangles
// rather than run through vertex columns (where every triangle at the vertex reports the crossing).
void BM_Raycast_EmbreeSamePattern(benchmark::State& state) {
    pipewall::SynthParams p;
    p.length = kLength;
    p.outer_radius = 275.0;
    p.wall = 12.0;
    p.outer_pits = p.inner_pits = p.holes = 0;
    const pipewall::PipeModel model = pipewall::MakePipeModel(p);
    const auto caster = pipewall::MakeEmbreeRayCaster(
        pipewall::TessellateWall(model, pipewall::Wall::kInner, kMeshDx, kMeshDthetaDeg),
        pipewall::TessellateWall(model, pipewall::Wall::kOuter, kMeshDx, kMeshDthetaDeg));
    const pipewall::MapGrid grid =
        pipewall::NyquistGridForVoxel(5.0, kLength - 5.0, double(state.range(0)) / 10.0, 275.0);
    benchmark::DoNotOptimize(caster->CastRadial(grid).data());  // warm-up
    for (auto _ : state) {
        benchmark::DoNotOptimize(caster->CastRadial(grid).data());
    }
    state.SetItemsProcessed(state.iterations() * int64_t(grid.size()));
}
BENCHMARK(BM_Raycast_EmbreeSamePattern)->Arg(6)->Arg(8)->Arg(12)->Arg(20)->Arg(30)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
