#!/usr/bin/env python3
"""Read a nonexp sparse grid file (format versions 1 to 5, docs/grid-format.md) with numpy.

Usage: python3 tools/read_grid.py GRID [OUT_DIR]

Prints a summary as key=value lines. With OUT_DIR, also writes each channel as a dense float32
array OUT_DIR/<channel>.npy of shape (n, n, n) indexed [z, y, x] (0 where empty; a split voxel
shows its first part), each channel per payload slot as OUT_DIR/<channel>.payload.npy (length
occupied + split voxels), the split records decoded (the SPLIT dtype: slot, normal, offset) as OUT_DIR/splits.npy and, for
n <= 32, OUT_DIR/slots.npy with every voxel's payload slot (-1 where empty) as looked up by slot()
and OUT_DIR/parts.npy with part() of every split voxel at the points {0, 1/4, ..., 1}^3
(shape (splits, 125), point u = (a, b, c) / 4 at index a + 5 b + 25 c).

The reader between the two marker lines is the snippet printed in docs/grid-format.md; a test
(grid/tests/python_reader.rs) checks they are identical and runs this script on files the Rust
writer produced.
"""

# --- reader: begin ---
import struct, zlib
import numpy as np

BRICK = np.dtype([("mask", "<u8", 8), ("first", "<u4"), ("prefix", "<u2", 8)])  # 84 bytes, packed
SPLIT_RECORD = np.dtype([("slot", "<u4"), ("codes", "<i2", 2), ("offset", "<f4")])  # 12 bytes (v4)
SPLIT = np.dtype([("slot", "<u4"), ("normal", "<f4", 3), ("offset", "<f4")])  # decoded
NAMES = {0: "sigma_t", 1: "gamma", 2: "albedo_r", 3: "albedo_g", 4: "albedo_b",
         5: "sggx_xx", 6: "sggx_yy", 7: "sggx_zz", 8: "sggx_xy", 9: "sggx_xz", 10: "sggx_yz"}

def read_grid(path):
    data = open(path, "rb").read()
    if data[:8] != b"NONEXPG\0":
        raise ValueError("not a nonexp grid file (bad magic)")
    (version,) = struct.unpack_from("<I", data, 8)
    if version not in (1, 2, 3, 4, 5):
        raise ValueError(f"unsupported version {version}")
    if zlib.crc32(data[:-4]) != struct.unpack_from("<I", data, len(data) - 4)[0]:
        raise ValueError("checksum mismatch")
    n, b, ox, oy, oz, vs, occ, nb, nch, flags, k = struct.unpack_from("<2I4f5I", data, 12)
    k = k if flags & 1 else 0  # split voxels (flag 1, version 4)
    off = 64
    table = np.frombuffer(data, "<u4", b**3, off).reshape(b, b, b)  # [bz, by, bx]
    off += 4 * b**3
    bricks = np.frombuffer(data, BRICK, nb, off)
    off += BRICK.itemsize * nb
    records = np.frombuffer(data, SPLIT_RECORD, k, off)  # ascending slot; 2nd part at occ + index
    off += SPLIT_RECORD.itemsize * k
    scene_bounds = None  # the box of the grid's source, lo then hi (flag 2, version 5)
    if flags & 2:
        lo_hi = np.frombuffer(data, "<f4", 6, off)
        scene_bounds = (tuple(lo_hi[:3]), tuple(lo_hi[3:]))
        off += 24
    splits = np.zeros(k, SPLIT)
    splits["slot"], splits["offset"] = records["slot"], records["offset"]
    splits["normal"] = octahedral(records["codes"])
    m = occ + k  # payload slots
    channels = {}
    for _ in range(nch):
        kind, storage = struct.unpack_from("<2I", data, off)
        off += 8
        if storage == 0:  # one value for every payload slot
            values = np.full(m, np.frombuffer(data, "<f4", 1, off)[0], np.float32)
            off += 4
        elif storage == 1:  # f32 per payload slot
            values = np.frombuffer(data, "<f4", m, off)
            off += 4 * m
        elif storage == 4:  # IEEE half float per payload slot (version 3)
            values = np.frombuffer(data, "<f2", m, off).astype(np.float32)
            off += 2 * m
        elif storage in (2, 3):  # 8- or 16-bit codes over [lo, hi] (version 3)
            lo, hi = np.frombuffer(data, "<f4", 2, off)
            dtype, top = ("<u1", 255) if storage == 2 else ("<u2", 65535)
            q = np.frombuffer(data, dtype, m, off + 8).astype(np.float32)
            values = lo + (hi - lo) * (q / np.float32(top))
            off += 8 + np.dtype(dtype).itemsize * m
        else:
            raise ValueError(f"unknown storage tag {storage}")
        channels[NAMES[kind]] = values
    channels.setdefault("gamma", np.ones(m, np.float32))
    return dict(n=n, origin=(ox, oy, oz), voxel_size=vs, table=table, bricks=bricks, occupied=occ,
                splits=splits, scene_bounds=scene_bounds, channels=channels)

def octahedral(codes):
    """Normals (float32, |x| + |y| + |z| = 1) of octahedral 16-bit codes, shape (k, 2)."""
    one, uv = np.float32(1), np.clip(codes, -16384, 16384).astype(np.float32) / np.float32(16384)
    u, v = uv[:, 0], uv[:, 1]
    z = one - np.abs(u) - np.abs(v)
    sign = lambda t: np.where(t >= 0, one, -one)
    x = np.where(z < 0, (one - np.abs(v)) * sign(u), u)
    y = np.where(z < 0, (one - np.abs(u)) * sign(v), v)
    return np.stack([x, y, z], axis=1).astype(np.float32)

def slot(g, i, j, k):
    """Payload slot of voxel (i, j, k) = (x, y, z), or None if it is empty."""
    bid = int(g["table"][k >> 3, j >> 3, i >> 3])
    if bid == 0xFFFFFFFF:
        return None
    brick, bit = g["bricks"][bid], (i & 7) + 8 * (j & 7)
    word = int(brick["mask"][k & 7])
    if not (word >> bit) & 1:
        return None
    return int(brick["first"]) + int(brick["prefix"][k & 7]) + bin(word & ((1 << bit) - 1)).count("1")

def part(g, s, u):
    """Payload slot of the part of the voxel at slot s that holds u, the point in the voxel's own
    index coordinates [0, 1]^3: s, or occupied + index for the second part of a split voxel."""
    sp = g["splits"]
    index = int(np.searchsorted(sp["slot"], s))
    if index == len(sp) or sp["slot"][index] != s:
        return s
    (a, b, c), d, u = sp["normal"][index], sp["offset"][index], np.asarray(u, np.float32)
    return g["occupied"] + index if a * u[0] + b * u[1] + c * u[2] - d > 0 else s  # in f32

def dense(g, name="sigma_t"):
    """A channel as a dense float32 array of shape (n, n, n) indexed [z, y, x], 0 where empty."""
    b, n, table = g["table"].shape[0], g["n"], g["table"]
    bits = np.unpackbits(np.ascontiguousarray(g["bricks"]["mask"]).view(np.uint8), axis=1, bitorder="little")
    slots = g["bricks"]["first"][:, None].astype(np.int64) + np.cumsum(bits, axis=1, dtype=np.int64) - 1
    out = np.zeros((8 * b,) * 3, np.float32)
    for bz, by, bx in zip(*np.nonzero(table != 0xFFFFFFFF)):
        bid, block = table[bz, by, bx], np.zeros(512, np.float32)  # block index x + 8 y + 64 z
        occupied = bits[bid].astype(bool)
        block[occupied] = g["channels"][name][slots[bid][occupied]]
        out[8 * bz:8 * bz + 8, 8 * by:8 * by + 8, 8 * bx:8 * bx + 8] = block.reshape(8, 8, 8)
    return out[:n, :n, :n]
# --- reader: end ---


def main(argv):
    if len(argv) not in (2, 3):
        print(__doc__.strip().splitlines()[2])
        return 2
    g = read_grid(argv[1])
    n = g["n"]
    print(f"n={n}")
    print("origin=" + ",".join(repr(float(c)) for c in g["origin"]))
    print(f"voxel_size={float(g['voxel_size'])!r}")
    print(f"occupied={g['occupied']}")
    print(f"splits={len(g['splits'])}")
    if g["scene_bounds"] is not None:
        print("scene_bounds=" + ",".join(repr(float(c)) for c in g["scene_bounds"][0] + g["scene_bounds"][1]))
    print(f"bricks={len(g['bricks'])}")
    print("channels=" + ",".join(sorted(g["channels"])))
    if len(argv) == 3:
        out = argv[2]
        for name, values in g["channels"].items():
            np.save(f"{out}/{name}.npy", dense(g, name))
            np.save(f"{out}/{name}.payload.npy", values)
        np.save(f"{out}/splits.npy", g["splits"])
        if n <= 32:
            slots = np.full((n, n, n), -1, np.float32)
            for k in range(n):
                for j in range(n):
                    for i in range(n):
                        s = slot(g, i, j, k)
                        if s is not None:
                            slots[k, j, i] = s
            np.save(f"{out}/slots.npy", slots)
            quarters = [np.float32(q) / 4 for q in range(5)]
            points = [(a, b, c) for c in quarters for b in quarters for a in quarters]
            parts = np.array([[part(g, int(s), u) for u in points] for s in g["splits"]["slot"]])
            np.save(f"{out}/parts.npy", parts.astype(np.float32).reshape(-1, len(points)))
    return 0


if __name__ == "__main__":
    import sys
    sys.exit(main(sys.argv))
