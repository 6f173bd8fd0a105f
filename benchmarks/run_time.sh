#!/usr/bin/env bash
# Whole-process time of `pipewall run` on held-out 2 M-point, 200 mm synth pipes, with and without
# output.upsampled_points (the upsampling issue's bounds: 8 s and 5 s on the 2-core machine),
# the two configurations alternating run by run so that a drifting machine moves both alike;
# wall and CPU seconds from /usr/bin/time, each stage's seconds from summary.json. With
# --baseline, that build (an earlier pipewall binary) runs in turn with this one, so that the
# ratio is read off runs taken side by side: this machine's speed drifts by 20 % from hour to hour.
#
#   benchmarks/run_time.sh [--seeds "57 58"] [--runs 3] [--baseline /path/to/old/pipewall]
# Writes benchmarks/results/run_time.json (every run) and run_time.md (medians).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
work="${WORK:-/tmp/pipewall_run_time}"
seeds="57 58"
runs=3
baseline=""
while (($#)); do
    case "$1" in
        --seeds) seeds="$2"; shift 2 ;;
        --runs) runs="$2"; shift 2 ;;
        --baseline) baseline="$2"; shift 2 ;;
        *) echo "unknown argument $1" >&2; exit 2 ;;
    esac
done
mkdir -p "$work" "$here/benchmarks/results"
records="$work/records.jsonl"
: > "$records"
for seed in $seeds; do
    synth="$work/synth_$seed"
    [[ -f "$synth/scan.ply" ]] || "$pipewall" synth -o "$synth" --seed "$seed" --ovality 0.002 \
        --density-ratio 4 > /dev/null
    for ((run = 1; run <= runs; ++run)); do
        for upsampled in false true; do
          for build in current ${baseline:+baseline}; do
            binary="$pipewall"
            [[ "$build" == baseline ]] && binary="$baseline"
            out="$work/run_${seed}_${upsampled}_${build}"
            rm -rf "$out"
            /usr/bin/time -f '%e %U %S %M' -o "$work/time.txt" "$binary" run "$synth/scan.ply" \
                -o "$out" --set "output.upsampled_points=$upsampled" > /dev/null
            python3 - "$seed" "$upsampled" "$run" "$build" "$work/time.txt" "$out/summary.json" \
                >> "$records" <<'PY'
import json, sys
seed, upsampled, run, build, time_file, summary_file = sys.argv[1:]
wall, user, system, peak_kb = open(time_file).read().split()[-4:]
summary = json.load(open(summary_file))
print(json.dumps({"seed": int(seed), "upsampled_points": upsampled == "true", "run": int(run),
                  "build": build,
                  "wall_s": float(wall), "cpu_s": float(user) + float(system),
                  "peak_mib": int(peak_kb) / 1024, "seconds_total": summary["seconds_total"],
                  "stages": {s["stage"]: s["seconds"] for s in summary["stages"]}}))
PY
          done
        done
    done
done
python3 - "$records" "$here/benchmarks/results" "$(nproc)" "$(git -C "$here" rev-parse --short HEAD)" \
    "$baseline" <<'PY'
import json, statistics, sys
records_file, results, cores, commit, baseline = sys.argv[1:]
records = [json.loads(line) for line in open(records_file)]
json.dump({"commit": commit, "cores": int(cores), "baseline": baseline or None, "runs": records},
          open(f"{results}/run_time.json", "w"), indent=1)
stages = list(dict.fromkeys(s for r in records for s in r["stages"]))
with open(f"{results}/run_time.md", "w") as md:
    md.write("# `pipewall run` time on held-out 2 M-point, 200 mm synth pipes (`benchmarks/run_time.sh`)\n\n")
    builds = list(dict.fromkeys(r["build"] for r in records))
    per_group = len(records) // len(builds) // 2 // len({r["seed"] for r in records})
    md.write(f"Commit {commit}, {cores} cores; medians of {per_group} alternating runs per seed, "
             "configuration and build" + (f" (baseline: {baseline})" if baseline else "") +
             "; bounds 5 s without and 8 s with output.upsampled_points.\n\n")
    md.write("| seed | upsampled_points | build | wall s | CPU s | peak MiB | " + " | ".join(stages) + " |\n")
    md.write("| --- | --- | --- | --- | --- | --- | " + " | ".join("---" for _ in stages) + " |\n")
    for seed in sorted({r["seed"] for r in records}):
        for upsampled in (False, True):
            for build in builds:
                group = [r for r in records if r["seed"] == seed and
                         r["upsampled_points"] == upsampled and r["build"] == build]
                med = lambda f: statistics.median(f(r) for r in group)
                cells = [f"{med(lambda r: r['stages'].get(s, 0.0)):.2f}" for s in stages]
                md.write(f"| {seed} | {str(upsampled).lower()} | {build} | "
                         f"{med(lambda r: r['wall_s']):.2f} | {med(lambda r: r['cpu_s']):.1f} | "
                         f"{med(lambda r: r['peak_mib']):.0f} | " + " | ".join(cells) + " |\n")
    if baseline:
        md.write("\nWall-time ratio current / baseline, median over the runs taken side by side:\n\n")
        for seed in sorted({r["seed"] for r in records}):
            for upsampled in (False, True):
                wall = {(r["run"], r["build"]): r["wall_s"] for r in records
                        if r["seed"] == seed and r["upsampled_points"] == upsampled}
                ratios = [wall[(run, "current")] / wall[(run, "baseline")]
                          for run in sorted({run for run, _ in wall})]
                md.write(f"- seed {seed}, upsampled_points {str(upsampled).lower()}: "
                         f"{statistics.median(ratios):.3f}\n")
print(open(f"{results}/run_time.md").read())
PY
