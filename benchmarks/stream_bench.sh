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
# late or skipped, every instant complete but those at the run's ragged ends, where a camera had
# not started yet or had already sent its last frame), to $STREAM_BENCH_JSON
# (default benchmarks/results/stream_bench.json).
# Environment (benchmarks/stream_netns.sh sets them to put merger and senders on two hosts):
#   MERGE_HOST    address the merger binds and the senders connect to (default 127.0.0.1)
#   MERGE_EXEC    command prefix of the merger (e.g. `ip netns exec pw-merge`)
#   SEND_EXEC     command prefix of the senders and the recorder
#   MERGE_EXTRA   extra merger args (e.g. `--clock merger --write-dir DIR --write-every 30`)
#   CLOCK_OFFSETS one --clock-offset-ms per camera, space-separated (simulated host clocks)
#   PUBLISH_PORT  if set, the merger republishes on tcp://MERGE_HOST:PUBLISH_PORT and a
#                 `stream record` subscriber (SEND_EXEC) records it to a temporary folder;
#                 the verdict then also needs every instant recorded, without a gap
#   COMPETITOR    if 1, one CPU-bound process (`yes > /dev/null`) runs beside the benchmark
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
HOST=${MERGE_HOST:-127.0.0.1}
MERGE_EXEC=${MERGE_EXEC:-}
SEND_EXEC=${SEND_EXEC:-}
MERGE_EXTRA=${MERGE_EXTRA:-}
CLOCK_OFFSETS=${CLOCK_OFFSETS:-}
PUBLISH_PORT=${PUBLISH_PORT:-}
COMPETITOR_PID=""
if [ "${COMPETITOR:-0}" = 1 ]; then
    yes > /dev/null &
    COMPETITOR_PID=$!
fi
START_MS=${START_MS:-$(( 1000 + 1000 * CAMERAS ))}
START_NS=$(( $(date +%s%N) + START_MS * 1000000 ))
PUBLISH=""
[ -n "$PUBLISH_PORT" ] && PUBLISH="--publish tcp://$HOST:$PUBLISH_PORT"
# shellcheck disable=SC2086
$MERGE_EXEC "$BIN" stream merge --bind "tcp://$HOST:$PORT" --cameras "$CAMERAS" --fps "$FPS" \
    --timeout-ms 200 --idle-s 5 --report "$OUT/report.json" $PUBLISH $MERGE_EXTRA \
    > "$OUT/merge.log" 2>"$OUT/merge.err" &
MERGER=$!
sleep 0.5
RECORDER=""
if [ -n "$PUBLISH_PORT" ]; then
    # shellcheck disable=SC2086
    $SEND_EXEC "$BIN" stream record --connect "tcp://$HOST:$PUBLISH_PORT" --out "$OUT/recording" \
        --idle-s 4 --report "$OUT/record.json" > "$OUT/record.log" 2>&1 &
    RECORDER=$!
fi
PIDS=""
i=0
while [ "$i" -lt "$CAMERAS" ]; do
    # Whole ms; the start on this sender's (offset) clock, so that all start at once in real time.
    OFFSET=$(echo "$CLOCK_OFFSETS" | awk -v n=$((i + 1)) '{ print (n <= NF ? $n : 0) }')
    # shellcheck disable=SC2086
    $SEND_EXEC "$BIN" stream send --connect "tcp://$HOST:$PORT" --camera "$i" --fps "$FPS" \
        --frames "$FRAMES" --start-ns $((START_NS + OFFSET * 1000000)) --yaw-deg $((i * 45)) \
        --clock-offset-ms "$OFFSET" $EXTRA > "$OUT/send_$i.log" 2>&1 &
    PIDS="$PIDS $!"
    i=$((i + 1))
done
for p in $PIDS; do wait "$p"; done
wait "$MERGER"
[ -n "$RECORDER" ] && wait "$RECORDER"
[ -n "$COMPETITOR_PID" ] && kill "$COMPETITOR_PID"
cat "$OUT"/send_*.log
cat "$OUT/merge.log"
echo "partial instants logged: $(wc -l < "$OUT/merge.err")"
RECORDED=null
if [ -n "$PUBLISH_PORT" ]; then
    cat "$OUT/record.log"
    RECORDED=$(cat "$OUT/record.json" 2>/dev/null || echo null)
fi
# Sender lines: "camera 3: acquired 300, sent 300, dropped 0, missed periods 0, late start periods 0, caught up 0, ..."
SENDERS=$(sed -n 's/^camera \([0-9]*\): acquired \([0-9]*\), sent \([0-9]*\), dropped \([0-9]*\), missed periods \([0-9]*\), late start periods \([0-9]*\), caught up \([0-9]*\).*/{"camera":\1,"acquired":\2,"sent":\3,"dropped":\4,"missed_periods":\5,"late_start_periods":\6,"caught_up":\7}/p' \
    "$OUT"/send_*.log | paste -sd, -)
mkdir -p "$(dirname "$JSON")"
jq --argjson senders "[$SENDERS]" --arg extra "$EXTRA" --argjson cameras "$CAMERAS" \
    --argjson fps "$FPS" --argjson frames "$FRAMES" --argjson recorded "$RECORDED" \
    --arg host "$HOST" --arg merge_extra "$MERGE_EXTRA" --arg offsets "$CLOCK_OFFSETS" \
    --arg competitor "${COMPETITOR:-0}" \
    '. + {cameras_requested: $cameras, fps_requested: $fps, frames_per_camera: $frames,
          merge_host: $host, sender_args: $extra, merger_args: $merge_extra,
          clock_offsets_ms: $offsets, competitor: ($competitor == "1"),
          senders: $senders, recorder: $recorded,
          holds: (([.cameras[] | .dropped + .late] | add) == 0
                  and .instants_partial == .instants_partial_at_ends
                  and ([$senders[] | .dropped + .missed_periods + .late_start_periods] | add) == 0
                  and ([$senders[] | .acquired] | all(. == $frames))
                  and (.file_sink == null or .file_sink.busy == 0)
                  and ($recorded == null or ($recorded.instants == .instants_complete +
                       .instants_partial and $recorded.gaps == 0))),
          complete: (.instants_partial == .instants_partial_at_ends)}' \
    "$OUT/report.json" > "$JSON"
echo "holds (no drop, late frame, skipped or late-start period, partial instant between the run's ends, unwritten or unrecorded instant): $(jq .holds "$JSON")"
echo "every instant complete (at reduced density where the policy acted): $(jq .complete "$JSON")"
echo "report: $JSON"
