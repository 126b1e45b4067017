#!/usr/bin/env python3
"""The subcommands through Python (nonexp.voxelize, fit, render: the CLI's code in process)
against the `nonexp` binary, side by side: the same work, the same files, the wall time of each.

Usage: python3 tools/python_commands_timing.py [ROUNDS]

Each round runs, alternating, the binary (a subprocess, its start-up included) and the Python
call on the same inputs: voxelize city-building at 64^3, fit it (nonexp, 16 epochs), render the
fitted grid at 320x240 with 16 samples per pixel. Prints the median wall time of each over the
rounds and the ratio binary / Python (above 1: Python faster). The outputs of the two routes are
compared byte for byte (the grids; the images' pixels, whose files differ only in their
attributes if at all).
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import nonexp

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NONEXP = os.environ.get("NONEXP", os.path.join(ROOT, "target/release/nonexp"))


def timed(body):
    start = time.perf_counter()
    body()
    return time.perf_counter() - start


def main(argv):
    rounds = int(argv[1]) if len(argv) > 1 else 3
    work = tempfile.mkdtemp(prefix="nonexp-commands-")
    mesh = nonexp.scene("city-building", os.path.join(work, "cb.obj"))
    p = lambda name: os.path.join(work, name)  # noqa: E731
    cases = {
        "voxelize": (
            ["voxelize", mesh, "--res", "64", "-o", p("bin.nxg")],
            lambda: nonexp.voxelize(mesh, p("py.nxg"), res=64),
        ),
        "fit": (
            ["fit", p("bin.nxg"), mesh, "--model", "nonexp", "--epochs", "16", "-o", p("bin-fit.nxg")],
            lambda: nonexp.fit(p("py.nxg"), mesh, p("py-fit.nxg"), model="nonexp", epochs=16),
        ),
        "render": (
            ["render", p("bin-fit.nxg"), "--res", "320x240", "--spp", "16", "-o", p("bin.exr")],
            lambda: nonexp.render(p("py-fit.nxg"), p("py.exr"), res=(320, 240), spp=16),
        ),
    }
    times = {name: ([], []) for name in cases}
    for _ in range(rounds):
        for name, (args, call) in cases.items():
            binary, python = times[name]
            binary.append(timed(lambda: subprocess.run([NONEXP] + args, check=True, capture_output=True)))
            python.append(timed(call))
    for a, b in (("bin.nxg", "py.nxg"), ("bin-fit.nxg", "py-fit.nxg")):
        with open(p(a), "rb") as fa, open(p(b), "rb") as fb:
            if fa.read() != fb.read():
                sys.exit(f"{a} and {b} differ")
    bin_image = nonexp.render(p("bin-fit.nxg"), res=(320, 240), spp=16)
    if not np.array_equal(bin_image, nonexp.render(p("py-fit.nxg"), res=(320, 240), spp=16)):
        sys.exit("the images differ")
    print(f"{'command':<10} {'binary s':>9} {'Python s':>9} {'binary/Python':>14}   ({rounds} rounds, medians)")
    for name, (binary, python) in times.items():
        b, q = statistics.median(binary), statistics.median(python)
        print(f"{name:<10} {b:9.3f} {q:9.3f} {b / q:14.3f}")
    print(f"outputs identical; work directory {work}")


if __name__ == "__main__":
    main(sys.argv)
