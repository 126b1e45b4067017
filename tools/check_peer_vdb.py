#!/usr/bin/env python3
"""Check the OpenVDB peer's .vdb path (peer_march FILE.vdb ...) against an independent float64
NumPy reference built from OpenVDB's golden dumps (grid/tests/fixtures/vdb/*.expect.csv, written by
tools/make_vdb_fixtures.sh; the format is documented there).

Usage (from the project root):
    python3 tools/check_peer_vdb.py [--peer target/peer_openvdb/peer_march]
        [--fixtures grid/tests/fixtures/vdb] [--segments 3000] [--seed 1] [--keep DIR] [CASE ...]
CASE is FILE[:GRID[:SCALE]] relative to --fixtures, e.g. tiles.vdb or gamma.vdb:gamma:2;
without CASEs every valid fixture is checked. Needs numpy (e.g. /usr/bin/python3 after
`apt-get install python3-numpy`) and the peer built with ../shared/peers/openvdb/build.sh.

Reference (no OpenVDB code): sigma_t = SCALE * value on the dump's active voxels and tiles, 0
elsewhere. Voxel (i,j,k) is the index cell [i-0.5,i+0.5) x [j-0.5,j+0.5) x [k-0.5,k+0.5), index =
(world - translation) / voxel_size (the dump's uniform scale + translation map). For a segment
p(t) = p0 + t (p1 - p0), t in [0,1], it collects t = 0, 1 and every crossing of an index plane
m + 0.5 inside (0,1), sorts them, finds each piece's voxel from its midpoint (floor(index + 0.5)),
and sums tau = sigma * (t1 - t0) * |p1 - p0|; T = exp(-tau).

Segments (written to a CSV, endpoints rounded to float32 and printed with repr so both programs
read the same numbers): half with both endpoints uniform in the active world bbox grown by 20%
per side, half through the centre of a random active voxel (random direction, half-length up to
half the bbox diagonal), plus 60 axis-aligned ones through voxel centres or 1e-4 index units
beside cell faces and edges.
Prints max |T_peer - T_ref| per case and fails (exit 1) at >= 1e-5; also runs --xform naive (no
half-voxel shift) on the first case to show the comparison would catch a half-voxel error.
"""
import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

TOL = 1e-5
# (file, grid, expect, scale): every valid fixture; temperature values are ~300, so scale 0.002
DEFAULT_CASES = [
    ("fog_blosc.vdb", "density", "fog_blosc.expect.csv", 1.0),
    ("fog_blosc.vdb", "density", "fog_blosc.expect.csv", 4.0),
    ("fog_zip.vdb", "density", "fog_zip.expect.csv", 1.0),
    ("fog_none.vdb", "density", "fog_none.expect.csv", 1.0),
    ("fog_mask.vdb", "density", "fog_mask.expect.csv", 1.0),
    ("fog_half.vdb", "density", "fog_half.expect.csv", 1.0),
    ("fog_bg.vdb", "density", "fog_bg.expect.csv", 1.0),
    ("fog_noclass.vdb", "density", "fog_noclass.expect.csv", 1.0),
    ("tiles.vdb", "density", "tiles.expect.csv", 1.0),
    ("tiles.vdb", "density", "tiles.expect.csv", 0.1),
    ("gamma.vdb", "density", "gamma.density.expect.csv", 1.0),
    ("gamma.vdb", "gamma", "gamma.gamma.expect.csv", 2.0),
    ("multi.vdb", "density", "multi.density.expect.csv", 1.0),
    ("multi.vdb", "temperature", "multi.temperature.expect.csv", 0.002),
    ("double.vdb", "density", "double.expect.csv", 1.0),
]


def read_expect(path):
    head, tiles, vox = {}, [], []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            if line.startswith("#"):
                k, _, v = line[1:].strip().partition("=")
                head[k] = v
            elif line.startswith("tile,"):
                p = line.split(",")
                tiles.append((int(p[1]), int(p[2]), int(p[3]), int(p[4]), float(p[5])))
            else:
                p = line.split(",")
                vox.append((int(p[0]), int(p[1]), int(p[2]), float(p[3])))
    return head, tiles, vox


class Field:
    """Dense float64 copy of the active values over the active index bbox (0 outside / inactive)."""

    def __init__(self, head, tiles, vox, scale):
        # %.9g round-trips float32 only when parsed AS float32: round float grids' values to float32
        f32 = head["value_type"] == "float"
        val = (lambda v: float(np.float32(v))) if f32 else (lambda v: v)
        tiles = [(x, y, z, d, val(v)) for x, y, z, d, v in tiles]
        vox = [(i, j, k, val(v)) for i, j, k, v in vox]
        assert head["map_type"] in ("UniformScaleTranslateMap", "UniformScaleMap"), head["map_type"]
        self.h = float(head["voxel_size"])
        self.t = np.array([float(v) for v in head["translation"].split(",")])
        bb = [int(v) for v in head["index_bbox"].split(",")]
        self.lo = np.array(bb[:3])
        self.hi = np.array(bb[3:])
        shape = tuple(self.hi - self.lo + 1)
        self.a = np.zeros(shape)
        for x0, y0, z0, d, v in tiles:
            s = np.array([x0, y0, z0]) - self.lo
            self.a[s[0]:s[0] + d, s[1]:s[1] + d, s[2]:s[2] + d] = scale * v
        if vox:
            v = np.array(vox)
            ijk = v[:, :3].astype(np.int64) - self.lo
            self.a[ijk[:, 0], ijk[:, 1], ijk[:, 2]] = scale * v[:, 3]
        n = sum(d ** 3 for _, _, _, d, _ in tiles) + len(vox)
        assert n == int(head["active_voxel_count"]), (n, head["active_voxel_count"])
        self.vox = np.array([r[:3] for r in vox] + [t[:3] for t in tiles], dtype=np.float64)

    def to_index(self, w):
        return (w - self.t) / self.h

    def to_world(self, i):
        return i * self.h + self.t

    def T(self, p0w, p1w):
        p0, p1 = self.to_index(p0w), self.to_index(p1w)
        dw = p1w - p0w
        L = float(np.sqrt(dw @ dw))
        if L == 0.0:
            return 1.0
        d = p1 - p0
        ts = [np.array([0.0, 1.0])]
        for a in range(3):
            if d[a] != 0.0:
                lo, hi = sorted((p0[a], p1[a]))
                m = np.arange(np.floor(lo - 0.5), np.ceil(hi - 0.5) + 1) + 0.5  # planes m + 0.5
                t = (m - p0[a]) / d[a]
                ts.append(t[(t > 0.0) & (t < 1.0)])
        t = np.unique(np.concatenate(ts))
        mid = 0.5 * (t[:-1] + t[1:])
        c = np.floor(p0[None, :] + mid[:, None] * d[None, :] + 0.5).astype(np.int64) - self.lo
        inside = np.all((c >= 0) & (c <= (self.hi - self.lo)), axis=1)
        sig = np.zeros(len(mid))
        ci = c[inside]
        sig[inside] = self.a[ci[:, 0], ci[:, 1], ci[:, 2]]
        return float(np.exp(-np.sum(sig * np.diff(t)) * L))


def make_segments(field, n, rng):
    lo_w = field.to_world(field.lo - 0.5)
    hi_w = field.to_world(field.hi + 0.5)
    ext = hi_w - lo_w
    a, b = [], []
    n_box = n // 2
    a.append(rng.uniform(lo_w - 0.2 * ext, hi_w + 0.2 * ext, size=(n_box, 3)))
    b.append(rng.uniform(lo_w - 0.2 * ext, hi_w + 0.2 * ext, size=(n_box, 3)))
    n_vox = n - n_box
    c = field.to_world(field.vox[rng.integers(0, len(field.vox), n_vox)])
    u = rng.normal(size=(n_vox, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    r = rng.uniform(0.0, 0.5, size=(n_vox, 1)) * np.linalg.norm(ext)
    f = rng.uniform(0.0, 1.0, size=(n_vox, 1))
    a.append(c - f * r * u)
    b.append(c + (1.0 - f) * r * u)
    # axis-aligned through voxel centres (index x.0), and 1e-4 index units beside cell faces /
    # edges (x.5 +- 1e-4): with voxel size 0.05 and translation 1.5 no float32 world point lies
    # exactly on a cell face, so exactly-in-face segments would depend on the last bit of each
    # program's world -> index arithmetic
    k = 60
    c = field.vox[rng.integers(0, len(field.vox), k)]
    for j in range(k):
        ax = j % 3
        p = c[j].copy()
        eps = 1e-4 if j % 8 < 4 else -1e-4
        if j % 2:
            p[(ax + 1) % 3] += 0.5 + eps  # beside a cell face
        if j % 4 == 3:
            p[(ax + 2) % 3] += 0.5 - eps  # beside a cell edge
        q0, q1 = p.copy(), p.copy()
        q0[ax] = field.lo[ax] - 3.0
        q1[ax] = field.hi[ax] + 3.0
        a.append(field.to_world(q0)[None, :])
        b.append(field.to_world(q1)[None, :])
    a = np.concatenate(a).astype(np.float32).astype(np.float64)
    b = np.concatenate(b).astype(np.float32).astype(np.float64)
    return a, b


def run_peer(peer, vdb, grid, scale, segs_csv, out_csv, xform="centered"):
    cmd = [peer, vdb, segs_csv, "--check", out_csv, "--grid", grid, "--scale", repr(scale), "--xform", xform]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"peer failed: {' '.join(cmd)}\n{r.stderr}")
    return np.loadtxt(out_csv, dtype=np.float64, ndmin=1), r.stderr.strip()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--peer", default="target/peer_openvdb/peer_march")
    ap.add_argument("--fixtures", default="grid/tests/fixtures/vdb")
    ap.add_argument("--segments", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--keep", help="write the segment CSVs and peer outputs here")
    ap.add_argument("cases", nargs="*")
    args = ap.parse_args()
    if not os.access(args.peer, os.X_OK):
        sys.exit(f"{args.peer} not found: bash ../shared/peers/openvdb/build.sh {args.peer}")
    cases = []
    if args.cases:
        for c in args.cases:
            p = c.split(":")
            f = p[0]
            g = p[1] if len(p) > 1 else "density"
            s = float(p[2]) if len(p) > 2 else 1.0
            base = f[:-4]
            e = f"{base}.{g}.expect.csv" if os.path.exists(os.path.join(args.fixtures, f"{base}.{g}.expect.csv")) \
                else f"{base}.expect.csv"
            cases.append((f, g, e, s))
    else:
        cases = DEFAULT_CASES
    work = args.keep or tempfile.mkdtemp(prefix="check_peer_vdb_")
    os.makedirs(work, exist_ok=True)
    worst_all = 0.0
    ok = True
    for ci, (f, g, e, s) in enumerate(cases):
        head, tiles, vox = read_expect(os.path.join(args.fixtures, e))
        field = Field(head, tiles, vox, s)
        rng = np.random.default_rng(args.seed + ci)
        a, b = make_segments(field, args.segments, rng)
        tag = f"{f[:-4]}_{g}_{s:g}"
        segs_csv = os.path.join(work, f"{tag}_segs.csv")
        with open(segs_csv, "w") as fh:
            for p, q in zip(a, b):
                fh.write(",".join(repr(float(v)) for v in (*p, *q)) + "\n")
        ref = np.array([field.T(p, q) for p, q in zip(a, b)])
        out_csv = os.path.join(work, f"{tag}_T.csv")
        T, err = run_peer(args.peer, os.path.join(args.fixtures, f), g, s, segs_csv, out_csv)
        d = np.abs(T - ref)
        w = int(np.argmax(d))
        worst_all = max(worst_all, float(d[w]))
        passed = d[w] < TOL
        ok &= passed
        print(f"{f}:{g} scale={s:g} ({e}): {len(ref)} segments, {int(np.sum(ref < 1))} with T_ref<1, "
              f"min T_ref={ref.min():.3g}: max|T-T_ref|={d[w]:.3e} mean={d.mean():.2e} "
              f"(worst #{w}: T={T[w]:.12f} ref={ref[w]:.12f}) {'PASS' if passed else 'FAIL'}")
        if ci == 0:
            print("    " + err.replace("\n", "\n    "))
            Tn, _ = run_peer(args.peer, os.path.join(args.fixtures, f), g, s, segs_csv, out_csv + ".naive",
                             xform="naive")
            dn = np.abs(Tn - ref)
            print(f"    --xform naive (no +0.5 shift, wrong on purpose): max|T-T_ref|={dn.max():.3e}, "
                  f"{int(np.sum(dn >= TOL))} segments off by >= {TOL:g} (expected: large)")
    print(f"RESULT: {'PASS' if ok else 'FAIL'} max |T_peer - T_ref| over all cases = {worst_all:.3e} "
          f"(tolerance {TOL:g})")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
