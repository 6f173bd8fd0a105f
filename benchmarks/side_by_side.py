#!/usr/bin/env python3
"""Side-by-side timing of two or more pipewall_bench binaries (e.g. before and after a change).

The machines here drift by +-25 % within minutes, so the binaries run alternately, REPEATS rounds,
and each benchmark's best (minimum) time per binary is reported with the ratio to the first.

Usage: benchmarks/side_by_side.py FILTER REPEATS BINARY [BINARY ...]
  e.g. benchmarks/side_by_side.py 'FrameFilter_(sor|ror)_Pipewall' 4 old/pipewall_bench build/benchmarks/pipewall_bench
"""
import collections
import re
import subprocess
import sys


def main():
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    pattern, repeats, binaries = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
    best = collections.defaultdict(lambda: float("inf"))
    for _ in range(repeats):
        for binary in binaries:
            out = subprocess.run([binary, "--benchmark_filter=" + pattern], capture_output=True,
                                 text=True, check=True).stdout
            for line in out.splitlines():
                m = re.match(r"(BM_\S+)\s+([\d.]+) (ns|us|ms|s)\b", line)
                if m:
                    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[m.group(3)]
                    key = (binary, m.group(1))
                    best[key] = min(best[key], float(m.group(2)) * scale)
    names = sorted({name for _, name in best})
    print(f"best of {repeats} alternating rounds, ms")
    print("benchmark".ljust(44) + "".join(f"{i:>12}" for i in range(len(binaries))) + "   ratio 0/last")
    for name in names:
        times = [best[(b, name)] for b in binaries]
        print(name.ljust(44) + "".join(f"{t:12.2f}" for t in times) + f"   {times[0] / times[-1]:.2f}x")
    for i, binary in enumerate(binaries):
        print(f"{i}: {binary}")


if __name__ == "__main__":
    main()
