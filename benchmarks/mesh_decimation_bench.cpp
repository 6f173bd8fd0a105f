// output.mesh_tolerance on pipewall's own wall meshes: the outer wall of a synth pipe section
// (outer radius 275 mm, 12 mm wall, the paper-sized scan's 4 points/mm², 0.05 mm noise, pits)
// through `pipewall run`'s default filters, reconstructed at the paper's R = 2400 cell for a 1.5 m
// pipe (0.625 mm), decimated within t.
// Args: section length (mm), t (µm). Two lengths show the cost per triangle holds as the wall
// grows; the full 1.5 m wall is an extrapolation (benchmarks/results/mesh_decimation.md).
//
// One iteration each: a decimation takes tens of seconds, and its time, its memory and the
// distance are what is read, from the counters.

#include <benchmark/benchmark.h>
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <ctime>
#include <fstream>
#include <map>
#include <string>

#include "pipewall/filters/filter_chain.h"
#include "pipewall/pipeline/pipeline.h"
#include "pipewall/recon/mesh_decimation.h"
#include "pipewall/recon/wall_reconstruction.h"
#include "pipewall/synth/synth_pipe.h"
#include "recon/sampled_distance.h"

namespace {

using pipewall::TriangleMesh;

// R = 2400 cells along a 1500 mm pipe (benchmarks/scale_run.sh).
constexpr double kCellSize = 1500.0 / 2400.0;

const TriangleMesh& OuterWall(int length) {
    static std::map<int, TriangleMesh> walls;
    auto found = walls.find(length);
    if (found != walls.end()) return found->second;
    pipewall::SynthParams p;
    p.length = length;
    // The density of scale_run.sh's 20 M points on 1.5 m and a pit per wall every 20 mm; no
    // outliers, so the scan needs no filter, and no holes (their radii need a longer section).
    p.points = std::int64_t(20e6 * length / 1500.0);
    p.density_ratio = 5.0;
    p.outer_pits = std::max(1, length / 20);
    p.inner_pits = std::max(1, length / 20);
    p.holes = 0;
    p.end_outlier_clusters = 0;
    p.sparse_outliers = 0.0;
    const pipewall::SynthPipe pipe = pipewall::GenerateSynthPipe(p);
    // `pipewall run`'s default filters (a 1.2 mm voxel grid first): its meshes are smoother than
    // those of the raw scan and decimate 2.7-5.5 times further.
    const pipewall::PointCloud filtered =
        pipewall::RunFilterChain(pipe.scan.cloud, pipewall::PipelineConfig::DefaultFilters()).cloud;
    pipewall::ReconstructionParams r;
    r.cell_size = kCellSize;
    return walls[length] = pipewall::ReconstructWalls(filtered, r).outer;
}

double CpuSeconds() {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

// Linux's VmRSS / VmHWM (kB) of this process, bytes; -1 where /proc does not tell.
double StatusBytes(const std::string& key) {
    std::ifstream status("/proc/self/status");
    std::string word;
    while (status >> word) {
        if (word == key + ":") {
            double kb = 0.0;
            status >> kb;
            return 1024.0 * kb;
        }
    }
    return -1.0;
}

// Resets VmHWM to the current RSS (Linux >= 4.0): the peak read afterwards is the decimation's.
// Freed heap is given back first, so that what the decimation allocates shows as resident.
bool ResetPeakRss() {
    malloc_trim(0);
    std::ofstream clear("/proc/self/clear_refs");
    clear << "5";
    clear.close();
    return bool(clear);
}

void BM_Decimate_MarchingCubesWall(benchmark::State& state) {
    const TriangleMesh& wall = OuterWall(int(state.range(0)));
    const double tolerance = 1e-3 * double(state.range(1));
    pipewall::MeshDecimationResult result;
    double seconds = 0.0, cpu_seconds = 0.0, peak_growth = -1.0;
    for (auto _ : state) {
        result = {};
        const bool peak_known = ResetPeakRss();
        const double rss_before = StatusBytes("VmRSS");
        const auto start = std::chrono::steady_clock::now();
        const double cpu_start = CpuSeconds();
        result = pipewall::DecimateWithinTolerance(wall, tolerance);
        cpu_seconds += CpuSeconds() - cpu_start;
        seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (peak_known && rss_before >= 0.0) {
            peak_growth = std::max(peak_growth, StatusBytes("VmHWM") - rss_before);
        }
    }
    const pipewall::test::TwoSided d =
        pipewall::test::MeasureTwoSided(wall, result.mesh, tolerance);
    const double in = double(wall.triangles.size()), out = double(result.mesh.triangles.size());
    const double runs = double(state.iterations());
    state.counters["tri_in"] = in;
    state.counters["tri_out"] = out;
    state.counters["ratio"] = in / out;
    state.counters["us/tri"] = 1e6 * seconds / runs / in;
    state.counters["cpu_us/tri"] = 1e6 * cpu_seconds / runs / in;
    if (peak_growth >= 0.0) state.counters["peak_B/tri"] = peak_growth / in;
    state.counters["dist_mm"] = d.max();
    state.counters["in>out_mm"] = d.input_to_output;
    state.counters["out>in_mm"] = d.output_to_input;
}
BENCHMARK(BM_Decimate_MarchingCubesWall)
    ->ArgNames({"length_mm", "t_um"})
    ->ArgsProduct({{10, 20}, {10, 20, 50}})
    ->Iterations(1)
    ->Unit(benchmark::kSecond);

}  // namespace
