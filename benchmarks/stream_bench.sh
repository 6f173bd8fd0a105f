#!/bin/sh
# Streaming benchmark: N sender processes (one per camera, synthetic 640x480 frames at FPS,
# filtered and compressed) stream over loopback to one merger process, which prints per-camera
# fps, drops, bytes/frame, compression ratio, filter/codec ms and the p50/p99 latency.
# Each sender renders 4 synthetic frames (independent noise) at start-up and replays them at the
# camera rate ("acquisition"); all senders start capturing at the same instant, START_MS after
# launch (default 1 s + 1 s per camera: loading the binary and rendering take ~1 CPU-s each; a
# sender ready later counts the periods it missed as late start periods).
# Usage: benchmarks/stream_bench.sh [pipewall-binary] [cameras] [fps] [frames] [port] [extra sender args...]
# Writes the merger's report, with the senders' counters and a `holds` verdict (no frame dropped,
# late or skipped, every instant complete), to $STREAM_BENCH_JSON
# (default benchmarks/results/stream_bench.json).
set -eu
BIN=${1:-build/cli/pipewall}
CAMERAS=${2:-8}
FPS=${3:-30}
FRAMES=${4:-300}
PORT=${5:-5599}
shift $(( $# < 5 ? $# : 5 ))
EXTRA=${*:-"--filter passthrough:z:0:3500 --codec depth-zstd"}
JSON=${STREAM_BENCH_JSON:-$(dirname "$0")/results/stream_bench.json}
OUT=$(mktemp -d)
START_MS=${START_MS:-$(( 1000 + 1000 * CAMERAS ))}
START_NS=$(( $(date +%s%N) + START_MS * 1000000 ))
"$BIN" stream merge --bind "tcp://127.0.0.1:$PORT" --cameras "$CAMERAS" --timeout-ms 200 \
    --idle-s 5 --report "$OUT/report.json" > "$OUT/merge.log" 2>"$OUT/merge.err" &
MERGER=$!
sleep 0.5
PIDS=""
i=0
while [ "$i" -lt "$CAMERAS" ]; do
    # shellcheck disable=SC2086
    "$BIN" stream send --connect "tcp://127.0.0.1:$PORT" --camera "$i" --fps "$FPS" \
        --frames "$FRAMES" --start-ns "$START_NS" --yaw-deg $((i * 45)) $EXTRA \
        > "$OUT/send_$i.log" 2>&1 &
    PIDS="$PIDS $!"
    i=$((i + 1))
done
for p in $PIDS; do wait "$p"; done
wait "$MERGER"
cat "$OUT"/send_*.log
cat "$OUT/merge.log"
echo "partial instants logged: $(wc -l < "$OUT/merge.err")"
# Sender lines: "camera 3: acquired 300, sent 300, dropped 0, missed periods 0, late start periods 0, ..."
SENDERS=$(sed -n 's/^camera \([0-9]*\): acquired \([0-9]*\), sent \([0-9]*\), dropped \([0-9]*\), missed periods \([0-9]*\), late start periods \([0-9]*\).*/{"camera":\1,"acquired":\2,"sent":\3,"dropped":\4,"missed_periods":\5,"late_start_periods":\6}/p' \
    "$OUT"/send_*.log | paste -sd, -)
mkdir -p "$(dirname "$JSON")"
jq --argjson senders "[$SENDERS]" --arg extra "$EXTRA" --argjson cameras "$CAMERAS" \
    --argjson fps "$FPS" --argjson frames "$FRAMES" \
    '. + {cameras_requested: $cameras, fps_requested: $fps, frames_per_camera: $frames,
          sender_args: $extra, senders: $senders,
          holds: (([.cameras[] | .dropped + .late] | add) == 0 and .instants_partial == 0
                  and ([$senders[] | .dropped + .missed_periods + .late_start_periods] | add) == 0
                  and ([$senders[] | .acquired] | all(. == $frames)))}' \
    "$OUT/report.json" > "$JSON"
echo "holds (no drop, late frame, skipped or late-start period, partial instant): $(jq .holds "$JSON")"
echo "report: $JSON"
