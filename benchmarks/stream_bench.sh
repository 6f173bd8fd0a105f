#!/bin/sh
# Streaming benchmark: N sender processes (one per camera, synthetic 640x480 frames at FPS,
# filtered and compressed) stream over loopback to one merger process, which prints per-camera
# fps, drops, bytes/frame, compression ratio, filter/codec ms and the p50/p99 latency.
# Usage: benchmarks/stream_bench.sh [pipewall-binary] [cameras] [fps] [frames] [port] [extra sender args...]
set -eu
BIN=${1:-build/cli/pipewall}
CAMERAS=${2:-8}
FPS=${3:-30}
FRAMES=${4:-300}
PORT=${5:-5599}
shift $(( $# < 5 ? $# : 5 ))
EXTRA=${*:-"--filter passthrough:z:0:3500 --codec depth-zstd"}
OUT=$(mktemp -d)
"$BIN" stream merge --bind "tcp://127.0.0.1:$PORT" --cameras "$CAMERAS" --timeout-ms 200 \
    --idle-s 3 --report "$OUT/report.json" > "$OUT/merge.log" 2>"$OUT/merge.err" &
MERGER=$!
sleep 0.5
PIDS=""
i=0
while [ "$i" -lt "$CAMERAS" ]; do
    # shellcheck disable=SC2086
    "$BIN" stream send --connect "tcp://127.0.0.1:$PORT" --camera "$i" --fps "$FPS" \
        --frames "$FRAMES" --yaw-deg $((i * 45)) $EXTRA > "$OUT/send_$i.log" 2>&1 &
    PIDS="$PIDS $!"
    i=$((i + 1))
done
for p in $PIDS; do wait "$p"; done
wait "$MERGER"
cat "$OUT"/send_*.log
cat "$OUT/merge.log"
echo "partial instants logged: $(wc -l < "$OUT/merge.err")"
echo "report: $OUT/report.json"
