#!/usr/bin/env bash
# Real-scan conditions on synth pipes with analytic truth (the real-scans issue's held-out kind):
# 2M points, 200 mm, Ø 550, wall 12, ovality 0.003, density ratio 5, six debris clusters of
# 1,100-1,900 points 2-25 mm from the walls and beyond the ends, three holes; in the pipe frame,
# posed by rigid transforms (up to 5 km away), in metres, centimetres and inches, split into bore
# and outside files, and with every cluster at 2, 5, 10 or 20 mm. Default config but the map grid
# (the truth's: 0.5 mm x 0.25 deg) and no hole filling; for posed scans frame.x_direction and
# frame.theta_zero name the pose's images of +x and +y (the documented sign and theta origin).
#
#   benchmarks/real_scans.sh [--quick]      (--quick: one seed per case)
#
# Prints one line per case and writes benchmarks/results/real_scans.md.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
work="${WORK:-/tmp/pipewall_real_scans}"
seeds="101 102"
[[ "${1:-}" == --quick ]] && seeds="101"
mkdir -p "$work" "$here/benchmarks/results"
out="$here/benchmarks/results/real_scans.md"
common=(--ovality 0.003 --density-ratio 5 --cluster-points-min 1100 --cluster-points-max 1900)
spread=(--cluster-wall-distance-min 2 --cluster-wall-distance-max 25
        --cluster-end-distance-min 2 --cluster-end-distance-max 25)

# name | synth arguments | extra run arguments | inputs (scan, or bore+outside)
cases=(
    "in frame|${spread[*]}||scan"
    "posed 59 deg, 2.6 km|${spread[*]} --pose-axis 0.3,0.8,0.5 --pose-angle-deg 59 --pose-translation 1500000,-2000000,800000||scan"
    "axis near z, 5 km|${spread[*]} --pose-axis 0.1,1,0.05 --pose-angle-deg -88 --pose-translation -3000000,3500000,1800000||scan"
    "axis near y, metres|${spread[*]} --pose-axis 0.3,0.1,0.9 --pose-angle-deg 93 --pose-translation 1500,-1200,300 --units m||scan"
    "centimetres|${spread[*]} --units cm||scan"
    "inches (told)|${spread[*]} --units in|--set input.units=in|scan"
    "bore + outside files, posed|${spread[*]} --pose-axis 0.2,0.3,1 --pose-angle-deg 33 --pose-translation 800,-60,2500 --split-walls||split"
    "clusters at 2 mm|--cluster-wall-distance-min 2 --cluster-wall-distance-max 2 --cluster-end-distance-min 2 --cluster-end-distance-max 2||scan"
    "clusters at 5 mm|--cluster-wall-distance-min 5 --cluster-wall-distance-max 5 --cluster-end-distance-min 5 --cluster-end-distance-max 5||scan"
    "clusters at 10 mm|--cluster-wall-distance-min 10 --cluster-wall-distance-max 10 --cluster-end-distance-min 10 --cluster-end-distance-max 10||scan"
    "clusters at 20 mm|--cluster-wall-distance-min 20 --cluster-wall-distance-max 20 --cluster-end-distance-min 20 --cluster-end-distance-max 20||scan"
)

{
    echo "# Real-scan conditions on synth pipes (\`benchmarks/real_scans.sh\`)"
    echo
    echo "$(nproc) cores, load average before: $(cut -d' ' -f1-3 /proc/loadavg). Errors over every"
    echo "pixel the run measured (true holes included); missing = pixels without a value outside the"
    echo "true holes; axis error against the pose's true axis; run s is the whole \`pipewall run\`."
    echo
    echo "| case | seed | RMSE mm | p99 mm | max mm | missing | axis error deg | axis offset mm | units | run s |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
} > "$out.tmp"
index=0
for entry in "${cases[@]}"; do
    IFS='|' read -r name synth_args run_args inputs <<< "$entry"
    index=$((index + 1))
    for seed in $seeds; do
        synth="$work/case${index}_$seed"
        # shellcheck disable=SC2086
        [[ -f "$synth/synth.json" ]] || "$pipewall" synth -o "$synth" "${common[@]}" $synth_args --seed "$seed" > /dev/null
        # The pose's images of +x and +y, as the run's documented axis sign and theta = 0.
        read -r x_direction theta_zero < <(python3 - "$synth/synth.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["scan_pose"]["pipe_to_scan"]
col = lambda c: "[" + ",".join("%.15g" % m[r][c] for r in range(3)) + "]"
print(col(0), col(1))
PY
)
        files="$synth/scan.ply"
        [[ "$inputs" == split ]] && files="$synth/bore.ply $synth/outside.ply"
        run="$work/run${index}_$seed"
        cmp="$work/cmp${index}_$seed"
        rm -rf "$run" "$cmp"
        start=$(date +%s.%N)
        # shellcheck disable=SC2086
        "$pipewall" run $files -o "$run" --set map.x_min=0 --set map.x_max=200 \
            --set map.dx=0.5 --set map.dtheta_deg=0.25 --set hole_filling.enabled=false \
            --set output.meshes=false --set "frame.x_direction=$x_direction" \
            --set "frame.theta_zero=$theta_zero" $run_args > /dev/null 2> "$run.log"
        end=$(date +%s.%N)
        "$pipewall" compare "$synth/truth.exr" "$run/thickness.exr" -o "$cmp" > /dev/null
        python3 - "$name" "$seed" "$synth" "$run" "$cmp" "$start" "$end" <<'PY' | tee -a "$out.tmp"
import json, math, sys
name, seed, synth, run, cmp, start, end = sys.argv[1:]
c = json.load(open(f"{cmp}/comparison.json"))["stats"]
s = json.load(open(f"{run}/summary.json"))
pose = json.load(open(f"{synth}/synth.json"))["scan_pose"]
m = pose["pipe_to_scan"]
scale = 1.0 / math.sqrt(sum(m[r][0] ** 2 for r in range(3)))  # mm per scan unit
true_axis = [m[r][0] * scale for r in range(3)]
true_origin = [m[r][3] for r in range(3)]
fit = s["frame"]["fit"]
d, p = fit["axis_direction"], fit["axis_point"]
angle = math.degrees(math.acos(min(1.0, abs(sum(a * b for a, b in zip(d, true_axis))))))
gap = [(t - q) * scale for t, q in zip(true_origin, p)]
along = sum(g * a for g, a in zip(gap, d))
offset = math.sqrt(max(0.0, sum(g * g for g in gap) - along * along))
print(f"| {name} | {seed} | {c['rmse']:.4f} | {c['p99_abs']:.4f} | {c['max_abs']:.3f} | "
      f"{c['missing_in_b']} | {angle:.5f} | {offset:.4f} | {s['frame']['units']} | "
      f"{float(end) - float(start):.1f} |")
PY
    done
done
mv "$out.tmp" "$out"
echo "written: $out"
