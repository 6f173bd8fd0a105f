#!/bin/sh
# Streaming across two network namespaces: the merger on "host" pw-merge (10.77.0.1), the N
# senders and the `stream record` subscriber on "host" pw-send (10.77.0.2), joined by a veth
# pair, so every frame and every republished instant crosses a network interface instead of
# loopback. Runs benchmarks/stream_bench.sh with the merger writing every WRITE_EVERY-th merged
# cloud (PLY) and republishing every instant on PUB, which the recorder stores.
# Namespaces share the kernel's clock, so a second host's clock is simulated per sender with
# --clock-offset-ms (CLOCK_OFFSETS, default a spread over +-0.4 s) and the merger runs with
# --clock merger (its own clock decides; set MERGE_CLOCK=sender to see the difference).
# Needs root (ip netns, ip link); removes what it created on exit.
# Usage: benchmarks/stream_netns.sh [pipewall-binary] [cameras] [fps] [frames] [extra sender args...]
# Environment: STREAM_BENCH_JSON (default benchmarks/results/stream_netns.json), COMPETITOR=1
# (one `yes` beside it), NETEM (e.g. "delay 1ms": a tc-netem qdisc on both ends), WRITE_EVERY
# (default 30), CLOCK_OFFSETS, MERGE_CLOCK, BEHIND (sender --behind, default catch-up).
set -eu
BIN=$(realpath "${1:-build/cli/pipewall}")
CAMERAS=${2:-8}
FPS=${3:-30}
FRAMES=${4:-300}
shift $(( $# < 4 ? $# : 4 ))
BEHIND=${BEHIND:-catch-up}
EXTRA="${*:-"--filter passthrough:z:0:3500 --codec depth-zstd"} --behind $BEHIND"
DIR=$(cd "$(dirname "$0")" && pwd)
WORK=$(mktemp -d)
cleanup() {
    ip netns del pw-merge 2>/dev/null || true
    ip netns del pw-send 2>/dev/null || true
    rm -rf "$WORK"
}
trap cleanup EXIT INT TERM
cleanup
WORK=$(mktemp -d)
ip netns add pw-merge
ip netns add pw-send
ip link add pw-veth-m type veth peer name pw-veth-s
ip link set pw-veth-m netns pw-merge
ip link set pw-veth-s netns pw-send
ip -n pw-merge addr add 10.77.0.1/24 dev pw-veth-m
ip -n pw-send addr add 10.77.0.2/24 dev pw-veth-s
for ns in pw-merge pw-send; do
    ip -n "$ns" link set lo up
done
ip -n pw-merge link set pw-veth-m up
ip -n pw-send link set pw-veth-s up
if [ -n "${NETEM:-}" ]; then
    # shellcheck disable=SC2086
    ip netns exec pw-merge tc qdisc add dev pw-veth-m root netem $NETEM
    # shellcheck disable=SC2086
    ip netns exec pw-send tc qdisc add dev pw-veth-s root netem $NETEM
fi
OFFSETS=${CLOCK_OFFSETS:-"0 137 -212 388 -45 260 -390 91"}
STREAM_BENCH_JSON=${STREAM_BENCH_JSON:-$DIR/results/stream_netns.json} \
MERGE_HOST=10.77.0.1 \
MERGE_EXEC="ip netns exec pw-merge" \
SEND_EXEC="ip netns exec pw-send" \
MERGE_EXTRA="--clock ${MERGE_CLOCK:-merger} --write-dir $WORK/merged --write-every ${WRITE_EVERY:-30}" \
CLOCK_OFFSETS="$OFFSETS" \
PUBLISH_PORT=5600 \
    sh "$DIR/stream_bench.sh" "$BIN" "$CAMERAS" "$FPS" "$FRAMES" 5599 $EXTRA
echo "merged clouds written: $(ls "$WORK/merged" | wc -l) files, $(du -sh "$WORK/merged" | cut -f1)"
