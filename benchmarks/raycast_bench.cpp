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
// Beside the product's variants, two baselines written straight on Embree's API (no pipewall
// code in their loops), TBB-parallel like the product: two first-hit passes (one scene per wall,
// rtcIntersect1 without a filter) and one hit-collecting pass (one scene, a filter that keeps
// every crossing's distance). Their rays/s bound what the product's caster could reach.

#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <ctime>
#include <limits>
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
/// A cast of one grid takes 0.3–5 s: at least this long per variant, so every figure is a mean
/// over several casts rather than one cast that a noisy machine can halve.
constexpr double kMinSeconds = 3.0;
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

// Times `cast_grid()` (every ray of `grid`, after one warm-up) and reports rays/s, CPU-ns per ray
// and what the hits held: the one measurement every variant and baseline goes through.
template <class CastGrid>
void TimeCasts(benchmark::State& state, const MapGrid& grid, CastGrid&& cast_grid) {
    std::vector<RadialHit> hits = cast_grid();  // warm-up
    const std::clock_t cpu_start = std::clock();
    for (auto _ : state) {
        hits = cast_grid();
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

void RunCast(benchmark::State& state, RayTraversal traversal, bool parallel,
             bool coherent = true) {
    const RayCaster& caster = Caster(traversal, parallel, coherent);
    const MapGrid grid = BenchGrid(static_cast<int>(state.range(0)));
    TimeCasts(state, grid, [&] { return caster.CastRadial(grid); });
}

// The baselines' scenes: the walls shifted by the centre of their x extent like the product's,
// robust like the product's (rays through shared edges are not lost).
class BaselineScene {
   public:
    BaselineScene(const std::vector<const TriangleMesh*>& meshes, double x_offset,
                  RTCFilterFunctionN filter)
        : device_(rtcNewDevice(nullptr)), scene_(rtcNewScene(device_)) {
        rtcSetSceneFlags(scene_, RTC_SCENE_FLAG_ROBUST);
        for (unsigned w = 0; w < meshes.size(); ++w) {
            const TriangleMesh& mesh = *meshes[w];
            RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
            auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), mesh.vertices.size()));
            auto* t = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
                geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), mesh.triangles.size()));
            for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
                v[3 * i] = static_cast<float>(mesh.vertices[i].x() - x_offset);
                v[3 * i + 1] = mesh.vertices[i].y();
                v[3 * i + 2] = mesh.vertices[i].z();
            }
            for (std::size_t i = 0; i < mesh.triangles.size(); ++i)
                for (int c = 0; c < 3; ++c) t[3 * i + c] = static_cast<unsigned>(mesh.triangles[i][c]);
            if (filter) rtcSetGeometryIntersectFilterFunction(geom, filter);
            rtcCommitGeometry(geom);
            rtcAttachGeometryByID(scene_, geom, w);
            rtcReleaseGeometry(geom);
        }
        rtcCommitScene(scene_);
    }
    BaselineScene(const BaselineScene&) = delete;
    BaselineScene& operator=(const BaselineScene&) = delete;
    ~BaselineScene() {
        rtcReleaseScene(scene_);
        rtcReleaseDevice(device_);
    }
    RTCScene scene() const { return scene_; }

   private:
    RTCDevice device_;
    RTCScene scene_;
};

double PipeXOffset() {
    const Aabb box = BoundsOf(Pipe().outer.vertices);
    return 0.5 * (double{box.min.x()} + double{box.max.x()});
}

RTCRayHit RadialRay(float x, double theta) {
    RTCRayHit rh{};
    rh.ray.org_x = x;
    rh.ray.dir_y = static_cast<float>(std::cos(theta));
    rh.ray.dir_z = static_cast<float>(std::sin(theta));
    rh.ray.tfar = std::numeric_limits<float>::infinity();
    rh.ray.mask = 0xFFFFFFFFu;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    return rh;
}

// Casts every ray of the grid with `cast(x, theta)` (x in the baselines' shifted frame) on TBB.
template <class Cast>
void RunBaseline(benchmark::State& state, Cast&& cast) {
    const MapGrid grid = BenchGrid(static_cast<int>(state.range(0)));
    const double x_offset = PipeXOffset();
    TimeCasts(state, grid, [&] {
        std::vector<RadialHit> hits(grid.size());
        tbb::parallel_for(tbb::blocked_range<int>(0, grid.n_x), [&](const tbb::blocked_range<int>& rows) {
            for (int i = rows.begin(); i != rows.end(); ++i) {
                const float x = static_cast<float>(grid.X(i) - x_offset);
                for (int j = 0; j < grid.n_theta; ++j) hits[grid.Index(i, j)] = cast(x, grid.Theta(j));
            }
        });
        return hits;
    });
}

// Baseline 1: the inner wall is the first hit of the inner mesh, the outer wall the first hit of
// the outer mesh; one traversal of each scene per ray, no filter.
void BM_Raycast_BaselineTwoFirstHits(benchmark::State& state) {
    static const BaselineScene inner({&Pipe().inner}, PipeXOffset(), nullptr);
    static const BaselineScene outer({&Pipe().outer}, PipeXOffset(), nullptr);
    RunBaseline(state, [](float x, double theta) {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        RadialHit hit;
        for (const BaselineScene* wall : {&inner, &outer}) {
            RTCRayHit rh = RadialRay(x, theta);
            rtcIntersect1(wall->scene(), &context, &rh);
            if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) continue;
            (wall == &inner ? hit.inner : hit.outer) = rh.ray.tfar;
            ++hit.hit_count;
        }
        return hit;
    });
}
BENCHMARK(BM_Raycast_BaselineTwoFirstHits)->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();

// Baseline 2: one traversal of both walls per ray; the filter rejects every hit (so traversal
// goes on) after noting the nearest distance per wall and counting the crossings.
struct NearestPerWall {
    RTCIntersectContext rtc;  // first: Embree hands the filter this pointer back
    float nearest[2];
    unsigned count;
};

void KeepNearestPerWall(const RTCFilterFunctionNArguments* args) {
    auto* context = reinterpret_cast<NearestPerWall*>(args->context);
    for (unsigned lane = 0; lane < args->N; ++lane) {
        if (args->valid[lane] != -1) continue;
        args->valid[lane] = 0;
        const unsigned wall = RTCHitN_geomID(args->hit, args->N, lane);
        context->nearest[wall] = std::min(context->nearest[wall], RTCRayN_tfar(args->ray, args->N, lane));
        ++context->count;
    }
}

void BM_Raycast_BaselineOneCollectingPass(benchmark::State& state) {
    static const BaselineScene walls({&Pipe().inner, &Pipe().outer}, PipeXOffset(), KeepNearestPerWall);
    RunBaseline(state, [](float x, double theta) {
        NearestPerWall context;
        rtcInitIntersectContext(&context.rtc);
        context.nearest[0] = context.nearest[1] = std::numeric_limits<float>::infinity();
        context.count = 0;
        RTCRayHit rh = RadialRay(x, theta);
        rtcIntersect1(walls.scene(), &context.rtc, &rh);
        RadialHit hit;
        hit.inner = context.nearest[0];
        hit.outer = context.nearest[1];
        hit.hit_count = context.count;
        return hit;
    });
}
BENCHMARK(BM_Raycast_BaselineOneCollectingPass)->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();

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
BENCHMARK(BM_Raycast_EmbreeSingle)->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();

// Ray packets, one thread; coherent (the product) and without the flag (before issue 12).
void BM_Raycast_EmbreePacket(benchmark::State& state, RayTraversal traversal, bool coherent) {
    RunCast(state, traversal, false, coherent);
}
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 8, RayTraversal::kPacket8, true)
    ->ArgName("grid")->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 16, RayTraversal::kPacket16, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreePacket, 16_incoherent, RayTraversal::kPacket16, false)
    ->ArgName("grid")->Arg(0)->Arg(2)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();

// TBB over blocks of rays: what MeasureThickness runs (packet16 coherent is the product caster).
void BM_Raycast_EmbreeParallel(benchmark::State& state, RayTraversal traversal, bool coherent) {
    RunCast(state, traversal, true, coherent);
}
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, single, RayTraversal::kSingle, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet16, RayTraversal::kPacket16, true)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();
BENCHMARK_CAPTURE(BM_Raycast_EmbreeParallel, packet16_incoherent, RayTraversal::kPacket16, false)
    ->ArgName("grid")->Arg(0)->Arg(2)->Arg(3)->Unit(benchmark::kMillisecond)->MinTime(kMinSeconds)->UseRealTime();

}  // namespace
}  // namespace pipewall
