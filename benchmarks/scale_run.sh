#!/usr/bin/env bash
# The paper-sized case: a 1.5 m pipe section of 20 million points reconstructed at grid resolution
# R = 2400 (cells along the largest side of each wall's box: 0.625 mm here), end to end, with wall
# time and peak memory, and the accuracy against the analytic truth.
#
#   benchmarks/scale_run.sh [--points N] [--length MM] [--resolution R]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
work="${WORK:-/tmp/pipewall_scale}"
points=20000000
length=1500
resolution=2400
while (($#)); do
    case "$1" in
        --points) points="$2"; shift 2 ;;
        --length) length="$2"; shift 2 ;;
        --resolution) resolution="$2"; shift 2 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$work" "$here/benchmarks/results"
synth="$work/synth_${length}_${points}"
[[ -f "$synth/scan.ply" ]] || "$pipewall" synth -o "$synth" --length "$length" --points "$points" \
    --density-ratio 5 --outer-pits 40 --inner-pits 30 --holes 12 > /dev/null
rm -rf "$work/run" "$work/cmp"
/usr/bin/time -v "$pipewall" run "$synth/scan.ply" -o "$work/run" --set map.x_min=0 \
    --set "map.x_max=$length" --set map.dx=0.5 --set map.dtheta_deg=0.25 \
    --set hole_filling.enabled=false --set "reconstruction.grid_resolution=$resolution" \
    > "$work/run.log" 2> "$work/time.log"
"$pipewall" compare "$synth/truth.exr" "$work/run/thickness.exr" -o "$work/cmp" > /dev/null
python3 - "$work" "$points" "$length" "$resolution" "$(nproc)" <<'PY' | tee "$here/benchmarks/results/scale_run.md"
import json, re, sys
work, points, length, resolution, cores = sys.argv[1:]
t = open(f"{work}/time.log").read()
wall = re.search(r"Elapsed \(wall clock\) time.*: (.*)", t).group(1)
rss_gb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1)) / 1024 / 1024
cpu = float(re.search(r"User time \(seconds\): ([\d.]+)", t).group(1)) + float(re.search(r"System time \(seconds\): ([\d.]+)", t).group(1))
s = json.load(open(f"{work}/run/summary.json"))
c = json.load(open(f"{work}/cmp/comparison.json"))["stats"]
rec = next(x for x in s["stages"] if x["stage"] == "reconstruction")
print(f"# Scale run (`benchmarks/scale_run.sh`)\n")
print(f"{points} points, {length} mm pipe, R = {resolution}, {cores} cores\n")
print("| wall (h:mm:ss) | CPU s | peak RSS GiB | reconstruction s | mesh vertices | RMSE mm | p99 mm | max mm | missing outside holes |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
verts = rec["inner_wall"]["marching_cubes"]["vertices"] + rec["outer_wall"]["marching_cubes"]["vertices"]
print(f"| {wall} | {cpu:.0f} | {rss_gb:.2f} | {rec['seconds']:.0f} | {verts} | {c['rmse']:.4f} | {c['p99_abs']:.4f} | {c['max_abs']:.3f} | {c['missing_in_b']} |")
PY
