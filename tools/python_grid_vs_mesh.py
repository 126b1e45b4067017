#!/usr/bin/env python3
"""A fitted grid against its mesh through the Python package, with the noise taken out.

Usage: python3 tools/python_grid_vs_mesh.py [SCENE] [RES] [EPOCHS] [SPP]

Makes SCENE (default city-building), voxelizes it at RES^3 (64) and fits the non-exponential
model (EPOCHS, 16), all through nonexp.scene / voxelize / fit, then renders the mesh and the
fitted grid with nonexp.render at 160x120, SPP samples per pixel (256), seeds 1 and 2, the
default camera and lights. Prints (DESIGN.md section 4):

- MSE: the mean over both seeds of mean((grid - mesh)^2);
- var(X) = MSE(X seed 1, X seed 2) / 2, the noise of each renderer;
- bias^2 = MSE - var(grid) - var(mesh);
- brightness: the ratio of the image means (R + G + B, both seeds).
"""

import os
import sys
import tempfile

import numpy as np

import nonexp


def mse(a, b):
    return float(np.mean((a.astype(np.float64) - b) ** 2))


def main(argv):
    scene = argv[1] if len(argv) > 1 else "city-building"
    res = int(argv[2]) if len(argv) > 2 else 64
    epochs = int(argv[3]) if len(argv) > 3 else 16
    spp = int(argv[4]) if len(argv) > 4 else 256
    work = tempfile.mkdtemp(prefix="nonexp-grid-vs-mesh-")
    mesh = nonexp.scene(scene, os.path.join(work, "scene.obj"))
    nonexp.voxelize(mesh, os.path.join(work, "v.nxg"), res=res)
    fitted = os.path.join(work, "fit.nxg")
    nonexp.fit(os.path.join(work, "v.nxg"), mesh, fitted, model="nonexp", epochs=epochs)
    shots = {
        (name, seed): nonexp.render(path, os.path.join(work, f"{name}{seed}.exr"), res=(160, 120), spp=spp, seed=seed)
        for name, path in (("mesh", mesh), ("grid", fitted))
        for seed in (1, 2)
    }
    error = (mse(shots["grid", 1], shots["mesh", 1]) + mse(shots["grid", 2], shots["mesh", 2])) / 2
    var = {name: mse(shots[name, 1], shots[name, 2]) / 2 for name in ("mesh", "grid")}
    bias2 = error - var["grid"] - var["mesh"]
    mean = {name: float(shots[name, 1].sum() + shots[name, 2].sum()) for name in ("mesh", "grid")}
    print(f"{scene} {res}^3, nonexp fit {epochs} epochs, 160x120 at {spp} spp, seeds 1 and 2")
    print(f"MSE {error:.4e}  var(grid) {var['grid']:.3e}  var(mesh) {var['mesh']:.3e}")
    print(f"bias^2 {bias2:.4e} (x100: {100 * bias2:.4f})  brightness grid / mesh {mean['grid'] / mean['mesh']:.4f}")
    print(f"images in {work}")


if __name__ == "__main__":
    main(sys.argv)
