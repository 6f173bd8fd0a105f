#!/usr/bin/env bash
# CI, after the README commands (.ci/fresh_chroot.sh runs it in the same fresh chroot):
#   1. the test suite under AddressSanitizer + UBSan (clang-14, -O1, build-asan/), the slowest
#      tests (.ci/asan_skip_tests.txt) left to the Release run;
#   2. every libFuzzer target of fuzz/ for FUZZ_SECONDS (default 30) from its seed corpus, in the
#      same build; a crash, sanitizer report, leak of the RSS limit or timeout fails CI and prints
#      the input, to be kept under fuzz/regressions/<target>/ (replayed by ctest from then on);
#   3. the stream tests under ThreadSanitizer (build-tsan/, the stream module and its tests only).
# Needs what scripts/dev.sh installs (clang-14, its sanitizer and libFuzzer runtimes, llvm-14).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
jobs="$(nproc)"
fuzz_seconds="${FUZZ_SECONDS:-30}"
started=$SECONDS
stamp() { echo "[sanitize +$((SECONDS - started)) s] $*"; }

if ! command -v clang++-14 >/dev/null || ! command -v llvm-symbolizer-14 >/dev/null; then
    echo "sanitize.sh: clang-14 and llvm-14 are missing; run scripts/dev.sh first (it installs them)" >&2
    exit 1
fi
export ASAN_SYMBOLIZER_PATH=/usr/bin/llvm-symbolizer-14 TSAN_SYMBOLIZER_PATH=/usr/bin/llvm-symbolizer-14
# Leaks are not checked: Debian's OpenImageIO, PCL and TBB keep process-lifetime caches that
# LeakSanitizer would report on every test.
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:strict_string_checks=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

# Only -O1: sanitizer builds are for finding bugs, and -O2's compile time would double theirs.
# Line tables only: reports keep file:line for every frame; full debug info cost 16 % more compile
# CPU and 68 % larger objects on src/stream/organized_filters.cpp (PCL's filters included).
configure() {  # configure BUILD_DIR SANITIZE [extra cmake args]
    cmake -S "$here" -B "$1" -G Ninja -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 \
        -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" \
        -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -gline-tables-only -DNDEBUG" -DPIPEWALL_SANITIZE="$2" \
        -DPIPEWALL_BUILD_TESTS=ON -DPIPEWALL_BUILD_BENCHMARKS=OFF \
        "${@:3}" >/dev/null
}

# The slow tests run in the Release build only: the end-to-end accuracy runs of whole synthetic
# and real-scan pipes, the batch runs of several processes and the long parameter sweeps, listed
# in .ci/asan_skip_tests.txt with what each took (over 3 s in Release or 20 s under ASan on
# 2026-12-17; with them the ASan suite alone took 2281 s of CI's 5400). The code they reach is
# also reached by the faster unit, pipeline and batch tests that do run here, and by the fuzzers.
# CTest names a parameterized test "<name>  # GetParam() = ...", so a name ends at a space.
SLOW_TESTS="^($(grep -v '^#' "$here/.ci/asan_skip_tests.txt" | awk 'NF {print $1}' | sed 's/[.]/\\./g' |
    paste -sd '|'))( |\$)"

# Real-time loopback runs: senders keep 30 fps deadlines that an ASan build on a busy 2-core
# machine misses (measured 2026-12-17: five of them failed on counts of complete instants, none on
# a sanitizer report). Their threads run under TSan below; the merger, codec and recorder logic
# they drive is covered here by the other loopback tests, the Merger, codec and recording unit
# tests and the fuzzers.
REALTIME_TESTS='^(StreamLoopback\.(ThreeCamerasMergeEveryInstantWithoutDrops|AFloodOfHostileMessagesDoesNotStopGenuineCameras|DeadStalledAndGarbageSendersNeverStopTheMerger)|StreamOutput\.ASubscriberGetsEveryInstantAsMergedAndARecordingReplaysIt|Cli\.StreamRecordAndReplayOverCurve)$'

stamp "ASan + UBSan build (build-asan)"
asan="$here/build-asan"
configure "$asan" ON -DPIPEWALL_BUILD_FUZZERS=ON
cmake --build "$asan" -j "$jobs"
stamp "ASan + UBSan test suite, without the tests in .ci/asan_skip_tests.txt"
ctest --test-dir "$asan" --output-on-failure -j "$jobs" --timeout 1800 \
    -E "$SLOW_TESTS|$REALTIME_TESTS"

stamp "fuzzing: every target for $fuzz_seconds s"
fuzz_dir="$asan/fuzz"
run_dir="$fuzz_dir/run"
rm -rf "$run_dir"
fuzz_one() {  # fuzz_one TARGET
    local target=$1 log="$run_dir/$1.log" limits="-rss_limit_mb=2048"
    # The EXR reader's process grows by about 0.7 MB a run inside OpenImageIO/OpenEXR (2.2 GB after
    # 3,000 runs, while no input alone takes more than a few MB): for it only a single allocation
    # over 2 GB (a size taken from a header) is a finding, not the slow growth.
    [[ $target == exr_map ]] && limits="-rss_limit_mb=0 -malloc_limit_mb=2048"
    mkdir -p "$run_dir/$target/corpus" "$run_dir/$target/artifacts"
    if "$fuzz_dir/pipewall_fuzz_$target" -max_total_time="$fuzz_seconds" $limits \
        -timeout=20 -print_final_stats=1 -artifact_prefix="$run_dir/$target/artifacts/" \
        "$run_dir/$target/corpus" "$fuzz_dir/corpus/$target" >"$log" 2>&1; then
        echo "fuzz $target: $(grep -m1 -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$') runs, no finding"
        return 0
    fi
    echo "fuzz $target: FOUND A PROBLEM"
    tail -n 60 "$log"
    for artifact in "$run_dir/$target/artifacts"/*; do
        [[ -f $artifact ]] || continue
        echo "input $(basename "$artifact") (keep it as fuzz/regressions/$target/$(basename "$artifact"); base64):"
        base64 -w 0 "$artifact" | head -c 200000
        echo
    done
    return 1
}
export -f fuzz_one
export fuzz_dir run_dir fuzz_seconds
mkdir -p "$run_dir"
# shellcheck disable=SC2046
printf '%s\n' $(cat "$fuzz_dir/fuzzers.txt") | xargs -P "$jobs" -I{} bash -c 'fuzz_one {}'

stamp "ThreadSanitizer build of the stream tests (build-tsan)"
tsan="$here/build-tsan"
configure "$tsan" thread
cmake --build "$tsan" -j "$jobs" --target pipewall_stream_tests
stamp "ThreadSanitizer: stream tests"
export TSAN_OPTIONS="halt_on_error=1:exitcode=66:second_deadlock_stack=1:suppressions=$here/.ci/tsan.supp"
# These real-time tests assert counts and latencies that need their threads to keep 30 fps
# deadlines (the recorder sees no gap, every instant completes, a 1000 ms latency is measured
# within 5 ms). Under TSan's slowdown senders miss them: measured 2026-12-17, 3 gaps in every run
# of the first, alone or not, and on 2026-12-18, with other work on the machine, 13 of 15
# instants, 99 of 100 sends and a 1005.5 ms latency in the others; none with a TSan report;
# and on 2026-12-18, idle, a capture-to-release latency of 78.6 ms against the 50 ms bound of
# the merger's clock test (its assembly under TSan's slowdown). So
# here they run for their threads' races only: a TSan report (exit 66) or a crash fails CI, a
# failed count (exit 1) does not. The Release suite asserts the counts.
TIMING_BOUND=(
    StreamOutput.ASubscriberGetsEveryInstantAsMergedAndARecordingReplaysIt
    StreamLoopback.ThreeCamerasMergeEveryInstantWithoutDrops
    StreamLoopback.AFloodOfHostileMessagesDoesNotStopGenuineCameras
    StreamLoopback.DeadStalledAndGarbageSendersNeverStopTheMerger
    Merger.LatenciesBeyondTheirSampleSizeAreSampledUniformlyInBoundedMemory
    Merger.TimeStampsNoSenderMakesAreRefusedForEitherClock
)
timing_regex=$(printf '%s\n' "${TIMING_BOUND[@]}" | sed 's/[.]/\\./g' | paste -sd '|')
ctest --test-dir "$tsan" --output-on-failure -j "$jobs" --timeout 1800 -L '^stream$' \
    -E "^($timing_regex)\$"
for test in "${TIMING_BOUND[@]}"; do
    status=0
    "$tsan/tests/stream/pipewall_stream_tests" --gtest_filter="$test" >"$tsan/timing_bound.log" 2>&1 ||
        status=$?
    if [[ $status != 0 && $status != 1 ]]; then
        cat "$tsan/timing_bound.log"
        echo "ThreadSanitizer: $test reported a race or crashed (exit $status)" >&2
        exit 1
    fi
    stamp "ThreadSanitizer: $test ran its threads without a report (exit $status)"
done
stamp "sanitizers and fuzzers passed"
