#!/usr/bin/env bash
# CI, after the README commands (.ci/fresh_chroot.sh runs it in the same fresh chroot):
#   1. the test suite under AddressSanitizer + UBSan (clang-14, -O1, build-asan/), the tests slower
#      than SLOW_SECONDS in the Release run left to that run (SLOW_TESTS below);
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

# The slow tests run in the Release build only: every test that took over SLOW_SECONDS (default 3)
# there, by the cost ctest recorded in that run (scripts/dev.sh test, same tree). They are the
# end-to-end accuracy runs of whole synthetic and real-scan pipes and the batch runs of several
# processes (Release 3-70 s each, 5-10x that under ASan: with them the ASan suite took 2281 s of
# CI's 5400 on 2026-12-17); the code they reach is also reached by the faster unit, pipeline and
# batch tests that run here, and by the fuzzers. Measured 2026-12-17: 437 of 483 tests are under
# 3 s, 237 of the suite's 716 test-seconds.
slow_seconds="${SLOW_SECONDS:-3}"
release_costs="${PIPEWALL_BUILD_DIR:-$here/build}/Testing/Temporary/CTestCostData.txt"
if [[ ! -f $release_costs ]]; then
    echo "sanitize.sh: $release_costs is missing: run scripts/dev.sh test first (its test costs say which tests are too slow to run here)" >&2
    exit 1
fi
# CTestCostData.txt: "name runs average-seconds" per test, then "---" and the failed tests.
slow_tests="$(awk -v limit="$slow_seconds" '$0 == "---" {exit} NF == 3 && $3 > limit {print $1}' \
    "$release_costs" | sort -u)"
SLOW_TESTS="^($(sed 's/[.]/\\./g' <<<"$slow_tests" | paste -sd '|'))\$"

# Real-time loopback runs: senders keep 30 fps deadlines that an ASan build on a busy 2-core
# machine misses (measured 2026-12-17: four of them failed on counts of complete instants, none on
# a sanitizer report). Their threads run under TSan below; the merger, codec and recorder logic
# they drive is covered here by the other loopback tests, the Merger, codec and recording unit
# tests and the fuzzers.
REALTIME_TESTS='^(StreamLoopback\.(ThreeCamerasMergeEveryInstantWithoutDrops|AFloodOfHostileMessagesDoesNotStopGenuineCameras)|StreamOutput\.ASubscriberGetsEveryInstantAsMergedAndARecordingReplaysIt|Cli\.StreamRecordAndReplayOverCurve)$'

stamp "ASan + UBSan build (build-asan)"
asan="$here/build-asan"
configure "$asan" ON -DPIPEWALL_BUILD_FUZZERS=ON
cmake --build "$asan" -j "$jobs"
stamp "ASan + UBSan test suite, without the $(grep -c . <<<"$slow_tests" || true) tests over $slow_seconds s in Release:" $slow_tests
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
TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$here/.ci/tsan.supp" \
    ctest --test-dir "$tsan" --output-on-failure -j "$jobs" --timeout 1800 -L '^stream$'
stamp "sanitizers and fuzzers passed"
