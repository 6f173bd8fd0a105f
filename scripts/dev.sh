#!/usr/bin/env bash
# Sets up a fresh Debian 12 machine (as root), builds pipewall (Release) and then either runs the
# main job on the bundled sample (`sample`) or runs the whole test suite (`test`).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${PIPEWALL_BUILD_DIR:-$here/build}"
mode="${1:-}"
case "$mode" in
    sample|test) ;;
    *) echo "usage: $0 sample|test" >&2; exit 2 ;;
esac

packages=(
    build-essential cmake ninja-build pkg-config
    libeigen3-dev libtbb-dev libembree-dev libopenmesh-dev libpcl-dev
    # Maps are OpenEXR files; depth frames 16-bit PNG or TIFF (libpng-dev below).
    libopenexr-dev libtiff-dev
    # The tests only: OpenImageIO reads figures back and writes foreign images; oiiotool for
    # benchmarks/batch_campaign.sh.
    libopenimageio-dev openimageio-tools
    libcli11-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev libnanoflann-dev
    libzmq3-dev cppzmq-dev libzstd-dev zlib1g-dev libxxhash-dev
    # `stream send --kinect`: a live Kinect v1; its tests play recordings through fakenect.
    libfreenect-dev
    # .ci/sanitize.sh: clang with its sanitizer and libFuzzer runtimes, llvm-symbolizer.
    clang-14 libclang-rt-14-dev llvm-14
    # Figures: PLplot and its cairo drivers (loaded at run time), with a font for their text;
    # PNGs are drawn on a cairo picture and encoded with libpng.
    libplplot-dev plplot-driver-cairo fonts-dejavu-core libcairo2-dev libpng-dev
)
# Needed by the test suite only: the report is checked in a real headless browser, SVG figures
# by an XML parser.
if [[ "$mode" == test ]]; then
    packages+=(chromium libxml2-utils)
fi
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
    echo "installing: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

jobs="$(nproc)"
benchmarks=OFF
[[ "$mode" == test ]] && benchmarks=ON
cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
    -DPIPEWALL_BUILD_TESTS=ON -DPIPEWALL_BUILD_BENCHMARKS="$benchmarks" -DPIPEWALL_WITH_FREENECT=ON \
    >/dev/null

if [[ "$mode" == sample ]]; then
    # The sample needs the command-line tool only, not the test suite.
    cmake --build "$build" -j "$jobs" --target pipewall_cli
    out="$here/out/sample"
    "$build/cli/pipewall" run "$here/samples/pipe_scan.ply" -o "$out" \
        --config "$here/samples/pipelines/sample.json"
else
    cmake --build "$build" -j "$jobs"
    ctest --test-dir "$build" --output-on-failure -j "$jobs" --timeout 900
fi
