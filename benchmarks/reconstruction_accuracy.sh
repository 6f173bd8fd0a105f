#!/usr/bin/env bash
# Accuracy and speed of `pipewall run` on raw synth scans, against the analytic truth, for several
# seeds and (optionally) parameter variants, in one run. The pipe is the reconstruction issue's:
# 200 mm long, outer radius 275, wall 12, 2M points, σ 0.05, density ratio 5, outlier clusters,
# sparse outliers 0.1 %, three holes; map Δx 0.5 mm, Δθ 0.25°, no hole filling.
#
#   benchmarks/reconstruction_accuracy.sh [--seeds "1 2 3"] [--variant NAME "--set k=v ..."]...
#
# Prints one line per seed × variant and writes benchmarks/results/reconstruction_accuracy.md.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
work="${WORK:-/tmp/pipewall_accuracy}"
seeds="1 2 3"
names=(defaults)
sets=("")
while (($#)); do
    case "$1" in
        --seeds) seeds="$2"; shift 2 ;;
        --variant) names+=("$2"); sets+=("$3"); shift 3 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$work" "$here/benchmarks/results"
out="$here/benchmarks/results/reconstruction_accuracy.md"
{
    echo "# Reconstruction accuracy on synth pipes (\`benchmarks/reconstruction_accuracy.sh\`)"
    echo
    echo "$(nproc) cores, load average before: $(cut -d' ' -f1-3 /proc/loadavg)"
    echo
    echo "| seed | variant | RMSE mm | p99 mm | max mm | missing outside holes | finite in holes | reconstruction s | run s |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
} > "$out.tmp"
for seed in $seeds; do
    synth="$work/synth_$seed"
    [[ -f "$synth/scan.ply" ]] || "$pipewall" synth -o "$synth" --density-ratio 5 --seed "$seed" > /dev/null
    for k in "${!names[@]}"; do
        name="${names[$k]}"
        run="$work/run_${seed}_$name"
        cmp="$work/cmp_${seed}_$name"
        rm -rf "$run" "$cmp"
        start=$(date +%s.%N)
        # shellcheck disable=SC2086
        "$pipewall" run "$synth/scan.ply" -o "$run" --set map.x_min=0 --set map.x_max=200 \
            --set map.dx=0.5 --set map.dtheta_deg=0.25 --set hole_filling.enabled=false \
            --set output.meshes=false ${sets[$k]} > /dev/null
        end=$(date +%s.%N)
        "$pipewall" compare "$synth/truth.exr" "$run/thickness.exr" -o "$cmp" > /dev/null
        python3 - "$seed" "$name" "$run" "$cmp" "$start" "$end" <<'PY' | tee -a "$out.tmp"
import json, sys
seed, name, run, cmp, start, end = sys.argv[1:]
c = json.load(open(f"{cmp}/comparison.json"))["stats"]
s = json.load(open(f"{run}/summary.json"))
recon = next(x for x in s["stages"] if x["stage"] == "reconstruction")["seconds"]
print(f"| {seed} | {name} | {c['rmse']:.4f} | {c['p99_abs']:.4f} | {c['max_abs']:.3f} | "
      f"{c['missing_in_b']} | {c['b_finite_in_a_holes']} | {recon:.1f} | {float(end) - float(start):.1f} |")
PY
    done
done
mv "$out.tmp" "$out"
echo "written: $out"
