#!/usr/bin/env bash
# pipewall vs MeshLab 2020.09 "Marching Cubes (RIMLS)" on the same synthetic pipe, in one run.
#
#   benchmarks/meshlab_compare.sh [--quick] [--resolution N] [--work DIR] [--results DIR]
#                                 [--meshlab-sequential] [--report-only]
#   --report-only rebuilds the table and results files from an earlier --work DIR.
#
# 1. `pipewall synth` makes the pipe (full: 200 mm, 2M points, density ratio 5, otherwise the synth
#    defaults; --quick: 60 mm, 600k points, MeshLab resolution 400 instead of 800). Resolution counts
#    cells along the longest side of the 1.2x box, the pipe's diameter for both pipes: 400 gives
#    1.65 mm cells, too coarse for MeshLab to mesh the wall whole, so --quick only checks that
#    everything runs; `--quick --resolution 800` has the full run's 0.83 mm cells.
# 2. `pipewall run` on the scan, with the wall points written out: P/inner_points.ply and
#    P/outer_points.ply are the filtered, wall-classified points with oriented normals that pipewall's
#    own RIMLS meshes. The reconstruction time is the "reconstruction" stage of P/summary.json.
# 3. meshlabserver meshes those same two files with benchmarks/meshlab/rimls_mc.mlx (one process per
#    wall; both at once by default, because MeshLab's filter is single-threaded and the walls are
#    independent: the kindest wall time for MeshLab on 2 cores).
# 4. `pipewall run meshlab_inner.ply meshlab_outer.ply` measures MeshLab's meshes with the same rays
#    (NaN vertices, which MeshLab's filter can emit, and their faces are dropped first and counted).
# 5. Both maps are compared with the analytic truth, hole filling off, on the truth's grid.
#
# Prints a table and writes <results>/meshlab_compare{,_quick}.json and .md. It is a benchmark, not a
# test: it installs meshlab, xvfb, xauth, time and python3 with apt-get when they are missing.
# pipewall: $PIPEWALL, else <repo>/build/cli/pipewall (built by `bash scripts/dev.sh sample`).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
quick=0
work=""
results="$here/benchmarks/results"
meshlab_parallel=1
report_only=0
resolution_override=""
while (($#)); do
    case "$1" in
        --quick) quick=1 ;;
        --work) work="$2"; shift ;;
        --results) results="$2"; shift ;;
        --meshlab-sequential) meshlab_parallel=0 ;;
        --report-only) report_only=1 ;;
        --resolution) resolution_override="$2"; shift ;;
        -h|--help) sed -n '2,23p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1" >&2; exit 2 ;;
    esac
    shift
done

if ((quick)); then
    name=meshlab_compare_quick
    length=60; points=600000; resolution=400
else
    name=meshlab_compare
    length=200; points=2000000; resolution=800
fi
resolution="${resolution_override:-$resolution}"
density_ratio=5
work="${work:-${TMPDIR:-/tmp}/pipewall_$name}"

[[ -x "$pipewall" ]] || { echo "pipewall not found at $pipewall (build it or set PIPEWALL)" >&2; exit 1; }

missing=()
command -v meshlabserver >/dev/null || missing+=(meshlab)
command -v xvfb-run >/dev/null || missing+=(xvfb)
command -v xauth >/dev/null || missing+=(xauth)
[[ -x /usr/bin/time ]] || missing+=(time)
command -v python3 >/dev/null || missing+=(python3)
if ((${#missing[@]})); then
    echo "installing: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

log() { printf '[%s] %s\n' "$(date +%H:%M:%S)" "$*"; }

meshlab_wall() {
    # /usr/bin/time inside xvfb-run: it times meshlabserver alone, not the X server's start-up.
    xvfb-run -a /usr/bin/time -v -o "ML/$1.time" \
        meshlabserver -i "P/$1_points.ply" -o "ML/meshlab_$1.ply" -s rimls_mc.mlx > "ML/$1.log" 2>&1
}

run_benchmark() {
    local grid_sets status=0 inner_pid outer_pid
    # The truth's grid, hole filling off: every figure is "before hole filling".
    grid_sets=(--set hole_filling.enabled=false --set map.x_min=0 --set "map.x_max=$length"
               --set map.dx=0.5 --set map.dtheta_deg=0.25)

    log "synth: length $length mm, $points points, density ratio $density_ratio"
    "$pipewall" synth -o synth --length "$length" --points "$points" --density-ratio "$density_ratio" \
        > synth.log

    # The machine's load: wall times mean little on a busy machine, CPU seconds still do.
    cut -d' ' -f1-3 /proc/loadavg > load_before
    log "pipewall run (scan -> wall points, meshes, map)"
    /usr/bin/time -v -o pipewall.time "$pipewall" run synth/scan.ply -o P \
        --set output.wall_points=true "${grid_sets[@]}" > pipewall.log

    sed "s/@RESOLUTION@/$resolution/" "$here/benchmarks/meshlab/rimls_mc.mlx" > rimls_mc.mlx
    mkdir -p ML
    log "meshlabserver Marching Cubes (RIMLS), resolution $resolution, both walls $( ((meshlab_parallel)) && echo at once || echo one after the other)"
    echo "$meshlab_parallel" > ML/parallel
    date +%s.%N > ML/start
    if ((meshlab_parallel)); then
        meshlab_wall inner & inner_pid=$!
        meshlab_wall outer & outer_pid=$!
        wait "$inner_pid" || status=$?
        wait "$outer_pid" || status=$?
    else
        meshlab_wall inner || status=$?
        ((status)) || meshlab_wall outer || status=$?
    fi
    date +%s.%N > ML/end
    cut -d' ' -f1-3 /proc/loadavg > load_after
    if ((status)); then
        echo "meshlabserver failed (exit $status); logs: $work/ML/inner.log $work/ML/outer.log" >&2
        tail -n 20 ML/*.log >&2
        exit 1
    fi

    local wall measured=()
    for wall in inner outer; do
        python3 "$here/benchmarks/meshlab/drop_nonfinite.py" "ML/meshlab_$wall.ply" \
            "ML/meshlab_${wall}_finite.ply" > "ML/${wall}_finite.json"
        if [[ -e "ML/meshlab_${wall}_finite.ply" ]]; then
            log "MeshLab's $wall mesh: $(cat "ML/${wall}_finite.json")"
            measured+=("ML/meshlab_${wall}_finite.ply")
        else
            measured+=("ML/meshlab_$wall.ply")
        fi
    done
    log "pipewall run on MeshLab's meshes (inner outer)"
    "$pipewall" run "${measured[@]}" -o M "${grid_sets[@]}" > measure.log

    log "compare with the truth"
    "$pipewall" compare synth/truth.exr P/thickness.exr -o cmp_pipewall > /dev/null
    "$pipewall" compare synth/truth.exr M/thickness.exr -o cmp_meshlab > /dev/null
}

mkdir -p "$results"
if ((report_only)); then
    cd "$work"
else
    # Never wipe a directory this script did not make.
    if [[ -e "$work" && ! -e "$work/.meshlab_compare" ]]; then
        echo "$work exists and is not a work dir of this script; pick another --work" >&2
        exit 1
    fi
    rm -rf "$work"
    mkdir -p "$work"
    touch "$work/.meshlab_compare"
    cd "$work"
    run_benchmark
fi

python3 - "$work" "$results" "$name" "$resolution" "$length" "$points" "$density_ratio" "$(nproc)" "$pipewall" <<'EOF'
import json, os, re, sys

work, results, name, resolution, length, points, density_ratio, nproc, pipewall = sys.argv[1:]
os.chdir(work)
parallel = open("ML/parallel").read().strip()
ml_start, ml_end = (float(open(f"ML/{t}").read()) for t in ("start", "end"))

def gnu_time(path):
    """Wall s, CPU s (user + sys) and peak RSS (MB) from a `/usr/bin/time -v` report."""
    text = open(path).read()
    def field(label):
        return re.search(re.escape(label) + r": (.*)", text).group(1).strip()
    wall = 0.0
    for part in field("Elapsed (wall clock) time (h:mm:ss or m:ss)").split(":"):
        wall = wall * 60 + float(part)
    cpu = float(field("User time (seconds)")) + float(field("System time (seconds)"))
    return {"wall_s": wall, "cpu_s": cpu, "peak_rss_mb": int(field("Maximum resident set size (kbytes)")) / 1024}

def accuracy(path):
    s = json.load(open(path))["stats"]
    keys = ("rmse", "p99_abs", "max_abs", "bias", "missing_in_b", "b_finite_in_a_holes", "pixels")
    return {k: s[k] for k in keys}

def ply_counts(path):
    with open(path, "rb") as f:
        header = f.read(4096).split(b"end_header")[0].decode("ascii", "replace")
    counts = dict(re.findall(r"element (\w+) (\d+)", header))
    return {"vertices": int(counts.get("vertex", 0)), "faces": int(counts.get("face", 0))}

summary = json.load(open("P/summary.json"))
stages = [{"stage": s["stage"], "seconds": s["seconds"]} for s in summary["stages"]]
pw_run = gnu_time("pipewall.time")
pw_recon = next(s["seconds"] for s in stages if s["stage"] == "reconstruction")

def nonfinite(wall):
    r = json.load(open(f"ML/{wall}_finite.json"))
    return {k: r[k] for k in ("nonfinite_vertices", "dropped_faces")}

ml = {wall: gnu_time(f"ML/{wall}.time") | ply_counts(f"ML/meshlab_{wall}.ply") | nonfinite(wall)
      for wall in ("inner", "outer")}
ml_wall = ml_end - ml_start
ml_cpu = ml["inner"]["cpu_s"] + ml["outer"]["cpu_s"]

out = {
    "benchmark": name,
    "machine": {"nproc": int(nproc), "loadavg_1_5_15_before": open("load_before").read().split(),
                "loadavg_1_5_15_after_meshlab": open("load_after").read().split()},
    "input": {"length_mm": float(length), "points": int(points), "density_ratio": float(density_ratio),
              "synth": "pipewall synth defaults otherwise (outer radius 275, wall 12, sigma 0.05, "
                       "6 outlier clusters, 0.1 % sparse outliers, 3 holes)",
              "wall_points": {w: ply_counts(f"P/{w}_points.ply")["vertices"] for w in ("inner", "outer")},
              "map": {"dx_mm": 0.5, "dtheta_deg": 0.25, "hole_filling": False}},
    "pipewall": {
        "binary": pipewall,
        "version": summary.get("pipewall_version"),
        "reconstruction_s": pw_recon,
        "stages_s": stages,
        "run": pw_run,
        "meshes": {w: ply_counts(f"P/{w}_wall.ply") for w in ("inner", "outer") if os.path.exists(f"P/{w}_wall.ply")},
        "accuracy": accuracy("cmp_pipewall/comparison.json"),
    },
    "meshlab": {
        "version": "MeshLab 2020.09 (Debian meshlab), meshlabserver under xvfb-run",
        "filter": "Marching Cubes (RIMLS)",
        "parameters": {"FilterScale": 2, "ProjectionAccuracy": 1e-4, "MaxProjectionIters": 15,
                       "SigmaN": 0.75, "MaxRefittingIters": 3, "Resolution": int(resolution)},
        "walls_run": "concurrently (one process per wall)" if parallel == "1" else "one after the other",
        "wall_s": ml_wall,
        "cpu_s": ml_cpu,
        "peak_rss_mb": max(ml["inner"]["peak_rss_mb"], ml["outer"]["peak_rss_mb"]),
        "per_wall": ml,
        "accuracy": accuracy("cmp_meshlab/comparison.json"),
    },
}
out["ratio"] = {
    "meshlab_wall_over_pipewall_reconstruction_wall": ml_wall / pw_recon,
    "meshlab_wall_over_pipewall_whole_run_wall": ml_wall / pw_run["wall_s"],
    "meshlab_cpu_over_pipewall_whole_run_cpu": ml_cpu / pw_run["cpu_s"],
}

pa, ma = out["pipewall"]["accuracy"], out["meshlab"]["accuracy"]
rows = [
    ("reconstruction wall s", f"{pw_recon:.2f}", f"{ml_wall:.1f}"),
    ("whole run wall s", f"{pw_run['wall_s']:.2f}", "-"),
    ("CPU s", f"{pw_run['cpu_s']:.1f} (whole run)", f"{ml_cpu:.1f} (both walls)"),
    ("peak RSS MB", f"{pw_run['peak_rss_mb']:.0f} (whole run)", f"{out['meshlab']['peak_rss_mb']:.0f} (per process)"),
    ("RMSE mm", f"{pa['rmse']:.4f}", f"{ma['rmse']:.4f}"),
    ("p99 |error| mm", f"{pa['p99_abs']:.4f}", f"{ma['p99_abs']:.4f}"),
    ("max |error| mm", f"{pa['max_abs']:.4f}", f"{ma['max_abs']:.4f}"),
    ("missing outside true holes", str(pa["missing_in_b"]), str(ma["missing_in_b"])),
    ("finite inside true holes", str(pa["b_finite_in_a_holes"]), str(ma["b_finite_in_a_holes"])),
    ("mesh vertices (inner + outer)", f"{sum(m['vertices'] for m in out['pipewall']['meshes'].values()):,}",
     f"{ml['inner']['vertices'] + ml['outer']['vertices']:,}"),
    ("NaN vertices dropped", "-", str(ml["inner"]["nonfinite_vertices"] + ml["outer"]["nonfinite_vertices"])),
]
r = out["ratio"]
md = [f"# pipewall vs MeshLab RIMLS marching cubes ({name})", "",
      f"Pipe {length} mm, {int(points):,} points, density ratio {density_ratio}; MeshLab resolution "
      f"{resolution}; {nproc} cores; MeshLab walls run {out['meshlab']['walls_run']}; "
      "thickness maps before hole filling vs the analytic truth.", "",
      "| | pipewall | MeshLab 2020.09 |", "| --- | --- | --- |"]
md += [f"| {a.replace('|', chr(92) + '|')} | {b} | {c} |" for a, b, c in rows]
md += ["", f"Wall-time ratio (MeshLab both walls / pipewall reconstruction stage): "
       f"**{r['meshlab_wall_over_pipewall_reconstruction_wall']:.1f}x**; "
       f"vs pipewall's whole run: {r['meshlab_wall_over_pipewall_whole_run_wall']:.1f}x; "
       f"CPU ratio vs pipewall's whole run: {r['meshlab_cpu_over_pipewall_whole_run_cpu']:.1f}x.", "",
       "MeshLab's meshes are measured by `pipewall run meshlab_inner.ply meshlab_outer.ply`, which has no "
       "coverage mask, so wall MeshLab invents over holes shows up as finite pixels inside true holes. "
       "pipewall's reconstruction stage also classifies the points into walls and estimates their "
       "normals, which MeshLab is handed ready-made.", "",
       f"Load average (1, 5, 15 min) before pipewall: {' '.join(out['machine']['loadavg_1_5_15_before'])}; "
       f"after MeshLab: {' '.join(out['machine']['loadavg_1_5_15_after_meshlab'])} ({nproc} cores). "
       "Other jobs on the machine stretch both tools' wall times; CPU seconds are less affected."]
with open(os.path.join(results, name + ".json"), "w") as f:
    json.dump(out, f, indent=2)
    f.write("\n")
with open(os.path.join(results, name + ".md"), "w") as f:
    f.write("\n".join(md) + "\n")
w = max(len(a) for a, _, _ in rows)
print(f"\n{'':{w}}  {'pipewall':>24}  {'MeshLab 2020.09':>24}")
for a, b, c in rows:
    print(f"{a:{w}}  {b:>24}  {c:>24}")
print(f"\nratio (MeshLab wall / pipewall reconstruction wall): {r['meshlab_wall_over_pipewall_reconstruction_wall']:.1f}x")
print(f"results: {os.path.join(results, name)}.json / .md")
EOF
