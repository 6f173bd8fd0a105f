#!/usr/bin/env bash
# Paper 2's frame filters on one core, 640 x 480 frames (the real Kinect PCD and the synthetic
# scene): pipewall's organized filters with the kernels this CPU picks (AVX2 where it has it),
# again with PIPEWALL_DISABLE_AVX2=1 (the SSE2 kernels a CPU without AVX2 runs), and PCL's on
# the finite points, all in one run. Google Benchmark, REPEATS repetitions (default 5), medians;
# the issue's target is >= 30 fps for every filter.
# Usage: benchmarks/frame_filters.sh [build-dir]   (configured with -DPIPEWALL_BUILD_BENCHMARKS=ON)
# Writes benchmarks/results/frame_filters.json (both runs) and frame_filters.md.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$here/build}
bench=$build/benchmarks/pipewall_bench
repeats=${REPEATS:-5}
results=$here/benchmarks/results
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
run() {
    "$bench" --benchmark_filter="$1" --benchmark_repetitions="$repeats" \
        --benchmark_report_aggregates_only=true --benchmark_out="$2" \
        --benchmark_out_format=json > /dev/null
}
run 'FrameFilter' "$work/default.json"
PIPEWALL_DISABLE_AVX2=1 run 'FrameFilter_.*_Pipewall' "$work/sse2.json"
python3 - "$work" "$results" "$(grep -c ^processor /proc/cpuinfo)" <<'PY'
import json, re, sys
work, results, cores = sys.argv[1], sys.argv[2], sys.argv[3]
runs = {name: json.load(open(f"{work}/{name}.json")) for name in ("default", "sse2")}
json.dump(runs, open(f"{results}/frame_filters.json.tmp", "w"), indent=1)
medians = {}
for name, run in runs.items():
    for b in run["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        m = re.match(r"BM_FrameFilter_(\w+?)_(Pipewall|Pcl)/(\d)_median", b["name"])
        ms = b["real_time"] if b["time_unit"] == "ms" else b["real_time"] / 1e6
        medians[(m.group(1), m.group(2) + ("" if name == "default" else " SSE2"),
                 int(m.group(3)))] = ms
specs = {"passthrough": "pass-through z 0..3 m", "voxelgrid": "voxel grid 20 mm",
         "sor": "SOR K 10, m 1 (exact)", "sorwindow": "sorwindow K 10, m 1, w 3",
         "ror": "ROR r 50 mm, K 25", "ror_k200": "ROR r 50 mm, K 200"}
lines = ["# Frame filters, one core, 640 x 480 (benchmarks/frame_filters.sh)", "",
         f"{runs['default']['context']['date']}, {cores} cores; Google Benchmark medians of "
         f"{runs['default']['benchmarks'][0].get('repetitions', '?')} repetitions, ms per frame "
         "(fps). Frame 0 = real Kinect PCD, 1 = synthetic scene. Target: >= 30 fps.", "",
         "| filter | frame | pipewall | pipewall SSE2 | PCL |", "|---|---|---|---|---|"]
def cell(key):
    if key not in medians:
        return "–"
    fps = 1000 / medians[key]
    return f"{medians[key]:.1f} ({fps:.0f})" if fps >= 10 else f"{medians[key]:.1f} ({fps:.2f})"
for filt, label in specs.items():
    for frame in (0, 1):
        lines.append(f"| {label} | {('real', 'synthetic')[frame]} | "
                     f"{cell((filt, 'Pipewall', frame))} | {cell((filt, 'Pipewall SSE2', frame))} | "
                     f"{cell((filt, 'Pcl', frame))} |")
open(f"{results}/frame_filters.md.tmp", "w").write("\n".join(lines) + "\n")
PY
mv "$results/frame_filters.json.tmp" "$results/frame_filters.json"
mv "$results/frame_filters.md.tmp" "$results/frame_filters.md"
cat "$results/frame_filters.md"
