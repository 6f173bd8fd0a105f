#!/usr/bin/env bash
# The batch issue's check, end to end: a manifest of 20 synthetic scans (two corrupt, one not a
# pipe), run with --jobs 2, killed with SIGKILL at three random moments and rerun each time; the
# final summary must list 17 succeeded and 3 failed, every committed map equal to a clean run's,
# no staging left. With --slurm, the same manifest also goes through a real single-node Slurm job
# array (munge, slurmctld and slurmd started here; needs root and Debian's slurm-wlm and munge),
# and its collected summary must equal the single-machine one.
#
#   benchmarks/batch_campaign.sh [--slurm]
#
# Writes benchmarks/results/batch_campaign.md.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
pipewall="${PIPEWALL:-$here/build/cli/pipewall}"
work="${WORK:-/tmp/pipewall_batch_campaign}"
slurm=false
[[ "${1:-}" == --slurm ]] && slurm=true
mkdir -p "$work/scans"
cd "$work"

manifest="$work/campaign.csv"
echo "id,scan,truth,set" > "$manifest"
for k in $(seq 1 17); do
    d="scans/pipe$k"
    [[ -f "$d/scan.ply" ]] || "$pipewall" synth -o "$d" --length $((40 + 5 * (k % 5))) --points $((150000 + 20000 * (k % 4))) \
        --seed "$k" --ovality 0.002 --map-dtheta-deg 0.5 > /dev/null
    len=$((40 + 5 * (k % 5)))
    echo "pipe$k,$d/scan.ply,$d/truth.exr,\"map.x_min=0;map.x_max=$len;map.dx=0.5;map.dtheta_deg=0.5\"" >> "$manifest"
done
head -c 5000 scans/pipe1/scan.ply > scans/truncated.ply
printf 'ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\nnan 1 1\n' > scans/nan.ply
python3 - <<'PY'
import struct
pts = [(0.5 * i, 0.5 * j, 0.0) for i in range(300) for j in range(300)]
head = b"ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\nproperty float z\nend_header\n" % len(pts)
open("scans/plane.ply", "wb").write(head + b"".join(struct.pack("<fff", *p) for p in pts))
PY
echo "truncated,scans/truncated.ply,," >> "$manifest"
echo "nan,scans/nan.ply,," >> "$manifest"
echo "plane,scans/plane.ply,," >> "$manifest"

rows() {  # the comparable part of a summary: id, status, error, coverage, min thickness, RMSE
    python3 - "$1" <<'PY'
import json, sys
for r in json.load(open(sys.argv[1]))["scans"]:
    print(r["id"], r["status"].replace("skipped", "done"), r["error"], r["coverage"], r["min_thickness"], r["rmse"])
PY
}

rm -rf clean killed slurm
start=$(date +%s.%N)
"$pipewall" batch "$manifest" -o clean --jobs 2 > clean.log || true
clean_seconds=$(python3 -c "import time; print(round(time.time() - $start, 1))")
for round in 1 2 3; do
    "$pipewall" batch "$manifest" -o killed --jobs 2 > /dev/null 2>&1 &
    pid=$!
    sleep "$(python3 -c "import random; print(round(random.uniform(2, 25), 1))")"
    kill -9 "$pid" 2> /dev/null || true
    wait "$pid" 2> /dev/null || true
    echo "round $round: killed; committed so far: $(ls killed/scans 2> /dev/null | wc -l)"
done
"$pipewall" batch "$manifest" -o killed --jobs 2 > killed.log || true
python3 - <<'PY' | tee results.txt
import json, struct, subprocess
clean = json.load(open("clean/batch_summary.json"))
killed = json.load(open("killed/batch_summary.json"))
ok = sum(r["status"] != "failed" for r in killed["scans"])
failed = [r for r in killed["scans"] if r["status"] == "failed"]
print(f"after 3 kills and reruns: {ok} succeeded, {len(failed)} failed")
for r in failed:
    print(f"  {r['id']}: {r['error']}")
same = all(a["coverage"] == b["coverage"] and a["min_thickness"] == b["min_thickness"]
           for a, b in zip(clean["scans"], killed["scans"]))
print("coverage and minimum thickness equal to the clean run's:", same)
PY
for id in $(ls clean/scans); do
    cmp -s <(oiiotool --dumpdata "clean/scans/$id/thickness.exr" 2> /dev/null | tail -n +2) \
           <(oiiotool --dumpdata "killed/scans/$id/thickness.exr" 2> /dev/null | tail -n +2) \
        || echo "MAP DIFFERS: $id" | tee -a results.txt
done
left=$(find killed -name '.staging' -o -name '*.tmp*' | wc -l)
echo "staging or temporary files left: $left" | tee -a results.txt

if $slurm; then
    # A single-node cluster on this machine: munge for authentication, slurmctld and slurmd.
    host=$(hostname)
    memory=$(awk '/MemTotal/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
    cat > /etc/slurm/slurm.conf <<CONF
ClusterName=pipewall
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
NodeName=$host CPUs=$(nproc) RealMemory=$memory State=UNKNOWN
PartitionName=batch Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    [[ -f /etc/munge/munge.key ]] || { mungekey --create 2> /dev/null || /usr/sbin/create-munge-key; }
    chown -R munge: /etc/munge /run/munge /var/lib/munge /var/log/munge 2> /dev/null || true
    pgrep -x munged > /dev/null || su -s /bin/sh munge -c /usr/sbin/munged
    pgrep -x slurmctld > /dev/null || slurmctld
    pgrep -x slurmd > /dev/null || slurmd
    sleep 3
    scontrol update nodename="$host" state=resume 2> /dev/null || true
    sinfo
    job=$(PIPEWALL="$pipewall" sbatch --parsable --array=0-3 --cpus-per-task=1 --mem=2G \
        --output="$work/slurm-%A_%a.log" --chdir="$work" \
        "$here/docs/slurm/pipewall_batch.sbatch" "$manifest" "$work/slurm")
    echo "submitted job array $job"
    while squeue -h -j "$job" | grep -q .; do sleep 5; done
    "$pipewall" collect slurm > slurm.log || true
    if diff <(rows clean/batch_summary.json) <(rows slurm/batch_summary.json) > /dev/null; then
        echo "Slurm job array summary equals the single-machine one (20 rows)" | tee -a results.txt
    else
        echo "SLURM SUMMARY DIFFERS" | tee -a results.txt
        diff <(rows clean/batch_summary.json) <(rows slurm/batch_summary.json) | head | tee -a results.txt
    fi
fi
{
    echo "# Batch campaign check (\`benchmarks/batch_campaign.sh$($slurm && echo ' --slurm')\`)"
    echo
    echo "20 synthetic scans (150-210 k points, 40-60 mm; two corrupt, one a plane), --jobs 2, on"
    echo "$(nproc) cores; the clean batch took $clean_seconds s."
    echo
    echo '```'
    cat results.txt
    echo '```'
} > "$here/benchmarks/results/batch_campaign.md"
echo "written: $here/benchmarks/results/batch_campaign.md"
