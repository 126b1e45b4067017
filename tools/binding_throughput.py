#!/usr/bin/env python3
"""Batch transmittance through the Python and C bindings against the Rust batch API, side by side.

Usage: python3 tools/binding_throughput.py [CASES_DIR] [ROUNDS]

CASES_DIR holds the bench's shell and random24 cases as files (written by `cargo run --release
-p nonexp-measure --example binding_cases -- CASES_DIR`, made here when missing). Each round
times, on the same grid and the same 100,000 segments, the Rust batch API (`nonexp bench --grid
G --segments S --threads 2`: transmittance_many on a pool of 2 threads, median pass) and then
`nonexp.Grid.transmittance` (the same call under the binding, median of as many passes), then
`nonexp_grid_transmittance` from C (capi/examples/throughput.c, compiled with cc -O2 against the
release static library). Prints segments per second of each and the ratios to Rust, medians
over the rounds.
"""

import os
import re
import statistics
import subprocess
import sys
import time

import numpy as np

import nonexp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NONEXP = os.environ.get("NONEXP", os.path.join(ROOT, "target/release/nonexp"))
REPEAT = 20


def rust_rate(grid, segments):
    out = subprocess.run(
        [NONEXP, "bench", "--grid", grid, "--segments", segments, "--threads", "2", "--repeat", str(REPEAT)],
        check=True, capture_output=True, text=True).stdout
    line = next(l for l in out.splitlines() if l.startswith("parallel "))
    return float(re.search(r"segments_per_s=(\S+)", line).group(1))


def c_rate(program, grid, segments):
    out = subprocess.run([program, grid, segments, str(REPEAT)], check=True, capture_output=True, text=True).stdout
    return float(re.search(r"segments_per_s=(\S+)", out).group(1))


def build_c():
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "nonexp-capi"], check=True, cwd=ROOT)
    program = os.path.join(ROOT, "target/release/capi_throughput")
    subprocess.run(["cc", "-O2", os.path.join(ROOT, "capi/examples/throughput.c"), "-I", os.path.join(ROOT, "capi/include"),
                    os.path.join(ROOT, "target/release/libnonexp_capi.a"), "-lpthread", "-ldl", "-lm", "-o", program],
                   check=True)
    return program


def python_rate(grid, segments):
    passes = []
    for _ in range(REPEAT):
        start = time.perf_counter()
        grid.transmittance(segments)
        passes.append(time.perf_counter() - start)
    return len(segments) / statistics.median(passes)


def main(argv):
    cases = argv[1] if len(argv) > 1 else os.path.join(ROOT, "target/binding_cases")
    rounds = int(argv[2]) if len(argv) > 2 else 5
    if not os.path.exists(os.path.join(cases, "random24.nxg")):
        subprocess.run(["cargo", "run", "--release", "-q", "-p", "nonexp-measure", "--example",
                        "binding_cases", "--", cases], check=True, cwd=ROOT)
    program = build_c()
    print(f"batch transmittance, exact non-exponential, 2 threads, {rounds} alternating rounds")
    for name in ("shell128", "random24"):
        grid_path = os.path.join(cases, f"{name}.nxg")
        seg_path = os.path.join(cases, f"{name}_segments.csv")
        grid = nonexp.Grid.open(grid_path)
        segments = np.ascontiguousarray(np.loadtxt(seg_path, delimiter=",", dtype=np.float32))
        rust, python, c = [], [], []
        for _ in range(rounds):
            rust.append(rust_rate(grid_path, seg_path))
            python.append(python_rate(grid, segments))
            c.append(c_rate(program, grid_path, seg_path))
        r, p, cc = statistics.median(rust), statistics.median(python), statistics.median(c)
        print(f"  {name:9} rust {r:.4g} seg/s  python {p:.4g} seg/s  c {cc:.4g} seg/s  "
              f"python_vs_rust {p / r:.3f}  c_vs_rust {cc / r:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
