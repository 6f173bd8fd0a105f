// Frame filters of the streaming sender (paper 2, "Depth-frame filtering in distributed
// streaming") on one 640 × 480 frame, one thread: pipewall's organized filters against PCL's
// on the finite points. Each benchmark reports `fps` = frames filtered per second; the issue's
// target is >= 30 fps for every filter. sorwindow is the windowed SOR approximation
// (WindowedOutlierParams). Frame 0 is the real Kinect PCD (when the real data is
// present), frame 1 the synthetic scene.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <string>

#include "pipewall/reference/pcl_frame_filters.h"
#include "pipewall/stream/organized_filters.h"
#include "pipewall/stream/synthetic_frame.h"

namespace {

using pipewall::FrameFilterFunction;
using pipewall::Frame;
using pipewall::FrameFilterParams;

const Frame& BenchFrame(int which) {
    static const Frame real = [] {
        // The tests' copy of the real frames, unpacked into the build tree when tests are built.
        const std::string path = std::string(PIPEWALL_REAL_DATA_DIR) +
                                 "/pcl-kinect-frames/frame_20121214T142255.814212.pcd";
        return std::filesystem::exists(path) ? pipewall::ReadOrganizedPcd(path) : Frame{};
    }();
    static const Frame synthetic = pipewall::MakeSyntheticFrame(pipewall::SyntheticFrameParams{});
    return which == 0 ? real : synthetic;
}

// The paper's settings: K = 10 for SOR (exact, and the documented 7 x 7 window approximation),
// r = 50 mm and K = 25 for ROR, and the largest K of its ROR sweep at r = 50 mm (ror_k200).
FrameFilterParams BenchFilter(const std::string& name) {
    return pipewall::ParseFrameFilter(name == "passthrough" ? "passthrough:z:0:3000"
                                      : name == "voxelgrid" ? "voxelgrid:20"
                                      : name == "sor"       ? "sor:10:1"
                                      : name == "sorwindow" ? "sorwindow:10:1"
                                      : name == "ror_k200"  ? "ror:50:200"
                                                            : "ror:50:25");
}

void RunFrameFilter(benchmark::State& state, const std::string& filter,
                    const FrameFilterFunction& implementation) {
    const Frame& frame = BenchFrame(static_cast<int>(state.range(0)));
    if (frame.points.empty()) {
        state.SkipWithError("real Kinect frame not found");
        return;
    }
    const FrameFilterParams params = BenchFilter(filter);
    for (auto _ : state) {
        benchmark::DoNotOptimize(implementation(frame, params));
    }
    state.counters["fps"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

#define PIPEWALL_FRAME_FILTER_BENCH(filter)                                                  \
    void BM_FrameFilter_##filter##_Pipewall(benchmark::State& state) {                       \
        RunFrameFilter(state, #filter, pipewall::FilterFrame);                               \
    }                                                                                        \
    void BM_FrameFilter_##filter##_Pcl(benchmark::State& state) {                            \
        RunFrameFilter(state, #filter, pipewall::FilterFrameWithPcl);                        \
    }                                                                                        \
    BENCHMARK(BM_FrameFilter_##filter##_Pipewall)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond); \
    BENCHMARK(BM_FrameFilter_##filter##_Pcl)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)

PIPEWALL_FRAME_FILTER_BENCH(passthrough);
PIPEWALL_FRAME_FILTER_BENCH(voxelgrid);
PIPEWALL_FRAME_FILTER_BENCH(sor);
// PCL has no window: its column repeats the exact SOR.
void BM_FrameFilter_sorwindow_Pipewall(benchmark::State& state) {
    RunFrameFilter(state, "sorwindow", pipewall::FilterFrame);
}
BENCHMARK(BM_FrameFilter_sorwindow_Pipewall)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);
PIPEWALL_FRAME_FILTER_BENCH(ror);
PIPEWALL_FRAME_FILTER_BENCH(ror_k200);

}  // namespace
