#!/usr/bin/env python3
"""How much lower can the non-exponential model's L1 loss be than the exponential one's?

An idealised version of `nonexp fit` on one opaque plane, independent of the project's code:
the plane's occupied voxels are a homogeneous slab of normal thickness h voxels (a tilted plane
voxelized by box overlap occupies |n_x|+|n_y|+|n_z| = 5/3 voxels for the `plane` scene's normal;
an axis-aligned wall 1) with the plane inside it. Segments are drawn as the fit draws them: an
anchor uniform in the slab, a uniform direction, length 20 voxels, the anchor uniform along the
segment. The reference is binary visibility (1 if the segment does not cross the plane). A
per-voxel model that is homogeneous inside the slab sees only the chord length l inside it, so
its prediction is T(l) = f(sigma l, gamma). With SGGX extinction (sigma scaled by the projected
area |n . w| of the surface's microflakes, as `nonexp voxelize` stores it) the voxel sees the
normal depth l |n . w| instead of the chord. For each placement and both extinctions this prints
the lowest L1 loss of

  exp     f = exp(-sigma l)                     (best sigma)
  nonexp  f = g exp(-sigma l) + (1-g) max(0, 1 - sigma l / 2)   (best sigma and g)
  oracle  the best non-increasing T(l) of any shape (for binary references under L1 this is a
          threshold: T = 1 below some l*, 0 above), a bound for every isotropic homogeneous
          model whatever its kernel,

and the gains 1 - nonexp/exp and 1 - oracle/exp. Run: python3 tools/prefilter_bound.py
(numpy; deterministic; about five minutes).
"""
import numpy as np

N = 200_000
LENGTH = 20.0


def draw(rng, h, offset, placement, sggx=False):
    """Chord lengths inside the slab [-h/2, h/2] (times |cos| with `sggx`: the normal depth)
    and binary references (plane at `offset`)."""
    z = rng.uniform(-h / 2, h / 2, N)
    c = rng.uniform(-1.0, 1.0, N)  # direction cosine against the normal
    u = {"uniform": rng.uniform(0.0, 1.0, N), "start": np.zeros(N), "centre": np.full(N, 0.5)}[placement]
    z0 = z - u * LENGTH * c
    z1 = z0 + LENGTH * c
    lo, hi = np.minimum(z0, z1), np.maximum(z0, z1)
    inside = np.minimum(hi, h / 2) - np.maximum(lo, -h / 2)
    chord = inside if sggx else np.minimum(inside / np.maximum(np.abs(c), 1e-12), LENGTH)
    ref = ((lo > offset) | (hi < offset)).astype(float)
    return chord, ref


def best_kernel(chord, ref, gammas):
    best = np.inf
    for g in gammas:
        for sigma in np.geomspace(0.02, 60.0, 240):
            tau = sigma * chord
            t = g * np.exp(-tau) + (1.0 - g) * np.maximum(0.0, 1.0 - tau / 2.0)
            best = min(best, np.mean(np.abs(t - ref)))
    return best


def oracle(chord, ref):
    """Best threshold: T = 1 for l < l*, 0 for l >= l*; loss = (#ref 0 below + #ref 1 above) / N."""
    order = np.argsort(chord)
    r = ref[order]
    zeros_below = np.concatenate([[0.0], np.cumsum(1.0 - r)])
    ones_above = np.concatenate([np.cumsum(r[::-1])[::-1], [0.0]])
    return np.min(zeros_below + ones_above) / len(r)


def main():
    rng = np.random.default_rng(20261213)
    print("| extinction | slab | plane at | segment placement | exp | nonexp | oracle | nonexp gain | oracle gain |")
    print("|---|---|---|---|---:|---:|---:|---:|---:|")
    # (slab, plane offsets averaged over, placement): a tilted plane sits mid-slab; an
    # axis-aligned wall lies anywhere in its layer of voxels (each voxel fits its own wall).
    anywhere = [-0.45, -0.35, -0.25, -0.15, -0.05, 0.05, 0.15, 0.25, 0.35, 0.45]
    cases = [
        (5.0 / 3.0, [0.0], "uniform"),
        (5.0 / 3.0, [0.0], "start"),
        (5.0 / 3.0, [0.0], "centre"),
        (1.0, [0.0], "uniform"),
        (1.0, [0.3], "uniform"),
        (1.0, anywhere, "uniform"),
    ]
    for sggx in [False, True]:
        for h, offsets, placement in cases:
            losses = np.zeros(3)
            for offset in offsets:
                chord, ref = draw(rng, h, offset, placement, sggx)
                losses += [best_kernel(chord, ref, [1.0]), best_kernel(chord, ref, np.linspace(0.0, 1.0, 11)), oracle(chord, ref)]
            e, n, o = losses / len(offsets)
            name = "sggx" if sggx else "isotropic"
            at = f"{offsets[0]:+.1f}" if len(offsets) == 1 else "anywhere"
            print(f"| {name} | {h:.2f} | {at} | {placement} | {e:.4f} | {n:.4f} | {o:.4f} | {1 - n / e:.1%} | {1 - o / e:.1%} |")


if __name__ == "__main__":
    main()
