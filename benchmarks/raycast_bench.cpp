// Ray casting phase: Embree BVH build and radial ray traversal on a realistic pipe.
//
// The pipe is the synth module's default model (200 mm long, outer radius 275 mm, 12 mm wall,
// corrosion pits and holes), both walls tessellated at 0.25 mm × 0.05° (about 23 million
// triangles). Grids: the default map (dx 0.5 mm, dθ 0.25°) and a dense one (dx 0.25 mm,
// dθ 0.05°), both on the mesh's vertex rows and columns, where each wall crossing is reported by
// every triangle at the vertex; and the same two offset from the vertices (x from 0.1 mm, one
// column fewer per turn), as a scan's rays meet its mesh. Times are wall-clock (UseRealTime), so
// items_per_second reads as rays/s also for the TBB-parallel variants; cpu_ns_per_ray is the
// process's CPU time (all threads) per ray; hits_per_ray the raw crossings Embree reported.

#include <benchmark/benchmark.h>

#include <cmath>
#include <ctime>
#include <map>
#include <memory>
#include <tuple>
#include <vector>

#include "pipewall/map/thickness_map.h"
#include "pipewall/measure/embree_ray_caster.h"
#include "pipewall/synth/synth_pipe.h"

namespace pipewall {
namespace {

constexpr double kMeshDx = 0.25;
constexpr double kMeshDthetaDeg = 0.05;

struct BenchPipe {
    TriangleMesh inner;
    TriangleMesh outer;
};

const BenchPipe& Pipe() {
    static const BenchPipe pipe = [] {
        const PipeModel model = MakePipeModel(SynthParams{});
        return BenchPipe{TessellateWall(model, Wall::kInner, kMeshDx, kMeshDthetaDeg),
                         TessellateWall(model, Wall::kOuter, kMeshDx, kMeshDthetaDeg)};
    }();
    return pipe;
}

// One caster per variant, built once and shared by every ray benchmark.
const RayCaster& Caster(RayTraversal traversal, bool parallel, bool coherent) {
    static std::map<std::tuple<RayTraversal, bool, bool>, std::unique_ptr<RayCaster>> casters;
    auto& caster = casters[{traversal, parallel, coherent}];
    if (!caster) {
        EmbreeRayCasterParams params;
        params.traversal = traversal;
        params.parallel = parallel;
        params.coherent_packets = coherent;
        caster = MakeEmbreeRayCaster(Pipe().inner, Pipe().outer, params);
    }
    return *caster;
}

// 0, 1: on the mesh's vertices; 2, 3: the same steps offset from them.
MapGrid BenchGrid(int which) {
    MapGrid grid = which % 2 == 0 ? GridCovering(0.0, 200.0, 0.5, 0.25)
                                  : GridCovering(0.0, 200.0, 0.25, 0.05);
    if (which >= 2) {
        grid.x_start += 0.1;
        grid.n_x -= 1;
        grid.n_theta -= 1;
    }
    return grid;
}

void RunCast(benchmark::State& state, RayTraversal traversal, bool parallel,
             bool coherent = true) {
    const RayCaster& caster = Caster(traversal, parallel, coherent);
    const MapGrid grid = BenchGrid(static_cast<int>(state.range(0)));
    std::vector<RadialHit> hits = caster.CastRadial(grid);  // warm-up
    const std::clock_t cpu_start = std::clock();
    for (auto _ : state) {
        hits = caster.CastRadial(grid);
        benchmark::DoNotOptimize(hits.data());
    }
    const double cpu_seconds = double(std::clock() - cpu_start) / CLOCKS_PER_SEC;
    std::size_t two_walls = 0, crossings = 0;
    for (const RadialHit& h : hits) {
        two_walls += std::isfinite(h.inner) && std::isfinite(h.outer);
        crossings += h.hit_count;
    }
    const double rays = static_cast<double>(state.iterations()) * grid.size();
    state.SetItemsProcessed(static_cast<int64_t>(rays));
    state.counters["rays"] = static_cast<double>(grid.size());
    state.counters["both_walls"] = static_cast<double>(two_walls) / grid.size();
    state.counters["hits_per_ray"] = static_cast<double>(crossings) / grid.size();
    state.counters["cpu_ns_per_ray"] = cpu_seconds * 1e9 / rays;
    state.counters["triangles"] =
        static_cast<double>(Pipe().inner.triangles.size() + Pipe().outer.triangles.size());
}

void BM_Raycast_BuildBvh(benchmark::State& state) {
    const BenchPipe& pipe = Pipe();
    for (auto _ : state) {
        auto caster = MakeEmbreeRayCaster(pipe.inner, pipe.outer);
        benchmark::DoNotOptimize(caster.get());
    }
    state.SetItemsProcessed(
        static_cast<int64_t>(state.iterations() * (pipe.inner.triangles.size() + pipe.outer.triangles.size())));
}
BENCHMARK(BM_Raycast_BuildBvh)->Unit(benchmark::kMillisecond)->Iterations(2)->UseRealTime();

// Every variant on the same mesh and grids in one run, so each ratio is side by side. Grids 0 and 1
// run through the mesh's vertices, 2 and 3 do not.

// One ray at a time (rtcIntersect1 + the multi-hit filter), one thread: the plain-loop baseline.
void BM_Raycast_EmbreeSingle(benchmark::State& state) { RunCast(state, RayTraversal::kSingle, false); }
BENCHMARK(BM_Raycast_EmbreeSingle)->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Ray packets, one thread; coherent (the product) and without the flag (before issue 12).
void BM_Raycast_EmbreePacket(benchmark::State& state, RayTraversal traversal, bool coherent) {
    RunCast(state, traversal, false, coherent);
}
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 8, RayTraversal::kPacket8, true)
    ->ArgName("grid")->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 16, RayTraversal::kPacket16, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 16_incoherent, RayTraversal::kPacket16, false)
    ->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// TBB over blocks of rays: what MeasureThickness runs (packet16 coherent is the product caster).
void BM_Raycast_EmbreeParallel(benchmark::State& state, RayTraversal traversal, bool coherent) {
    RunCast(state, traversal, true, coherent);
}
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, single, RayTraversal::kSingle, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet16, RayTraversal::kPacket16, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet16_incoherent, RayTraversal::kPacket16, false)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace pipewall
