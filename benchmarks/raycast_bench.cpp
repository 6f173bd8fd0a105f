// Ray casting phase: Embree BVH build and radial ray traversal on a realistic pipe.
//
// The pipe is the synth module's default model (200 mm long, outer radius 275 mm, 12 mm wall,
// corrosion pits and holes), both walls tessellated at 0.25 mm × 0.05° (about 23 million
// triangles). Grids: the default map (dx 0.5 mm, dθ 0.25°) and a dense one (dx 0.25 mm,
// dθ 0.05°). Times are wall-clock (UseRealTime), so items_per_second reads as rays/s also for the
// TBB-parallel variants.

#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>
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

// One caster per traversal variant, built once and shared by every ray benchmark.
const RayCaster& Caster(RayTraversal traversal, bool parallel) {
    static std::unique_ptr<RayCaster> casters[4][2];
    auto& caster = casters[static_cast<int>(traversal)][parallel ? 1 : 0];
    if (!caster) {
        EmbreeRayCasterParams params;
        params.traversal = traversal;
        params.parallel = parallel;
        caster = MakeEmbreeRayCaster(Pipe().inner, Pipe().outer, params);
    }
    return *caster;
}

MapGrid BenchGrid(int which) {
    return which == 0 ? GridCovering(0.0, 200.0, 0.5, 0.25) : GridCovering(0.0, 200.0, 0.25, 0.05);
}

void RunCast(benchmark::State& state, RayTraversal traversal, bool parallel) {
    const RayCaster& caster = Caster(traversal, parallel);
    const MapGrid grid = BenchGrid(static_cast<int>(state.range(0)));
    std::vector<RadialHit> hits = caster.CastRadial(grid);  // warm-up
    for (auto _ : state) {
        hits = caster.CastRadial(grid);
        benchmark::DoNotOptimize(hits.data());
    }
    std::size_t two_walls = 0;
    for (const RadialHit& h : hits) two_walls += std::isfinite(h.inner) && std::isfinite(h.outer);
    state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * grid.size()));
    state.counters["rays"] = static_cast<double>(grid.size());
    state.counters["both_walls"] = static_cast<double>(two_walls) / grid.size();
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

// One ray at a time (rtcIntersect1 + the multi-hit filter), one thread: the plain-loop baseline.
void BM_Raycast_EmbreeSingle(benchmark::State& state) { RunCast(state, RayTraversal::kSingle, false); }
BENCHMARK(BM_Raycast_EmbreeSingle)->ArgName("grid")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// Ray packets, one thread.
void BM_Raycast_EmbreePacket(benchmark::State& state, RayTraversal traversal) { RunCast(state, traversal, false); }
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 4, RayTraversal::kPacket4)
    ->ArgName("grid")->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 8, RayTraversal::kPacket8)
    ->ArgName("grid")->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 16, RayTraversal::kPacket16)
    ->ArgName("grid")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

// TBB over blocks of rays: what MeasureThickness runs.
void BM_Raycast_EmbreeParallel(benchmark::State& state, RayTraversal traversal) { RunCast(state, traversal, true); }
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, single, RayTraversal::kSingle)
    ->ArgName("grid")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet8, RayTraversal::kPacket8)
    ->ArgName("grid")->Arg(0)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet16, RayTraversal::kPacket16)
    ->ArgName("grid")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace pipewall
