"""The subcommands in process: voxelize, fit and render give the files, arrays and messages of
the binary. The grids are checked with the format document's independent reader
(tools/read_grid.py), the images against closed forms (what a ray that misses the grid sees;
the white furnace)."""

import os
import sys
from pathlib import Path

import numpy as np
import pytest

import nonexp

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
import read_grid  # noqa: E402  (the reader printed in docs/grid-format.md)

from test_nonexp import write_constant_grid  # noqa: E402


@pytest.fixture(scope="module")
def plane(tmp_path_factory):
    directory = tmp_path_factory.mktemp("plane")
    return nonexp.scene("plane", directory / "plane.obj")


def test_voxelize_writes_the_grid_it_returns(plane, tmp_path):
    out = tmp_path / "plane.nxg"
    grid = nonexp.voxelize(plane, out, res=16, rays_per_voxel=8, isotropic=True)
    assert isinstance(grid, nonexp.Grid) and out.is_file()
    assert grid.resolution == 16 and grid.occupied_voxels > 0
    assert grid.channels == ("sigma_t", "gamma", "albedo_r", "albedo_g", "albedo_b")
    on_disk = read_grid.read_grid(out)
    assert on_disk["n"] == 16 and on_disk["occupied"] == grid.occupied_voxels
    for channel in grid.channels:
        np.testing.assert_array_equal(grid.dense(channel), read_grid.dense(on_disk, channel))
    sigma = grid.dense()
    assert sigma.shape == (16, 16, 16) and sigma.dtype == np.float32
    assert np.count_nonzero(sigma) == grid.occupied_voxels


def test_flags_reach_the_command(plane, tmp_path):
    full = nonexp.voxelize(plane, tmp_path / "full.nxg", res=8, rays_per_voxel=4)
    compact = nonexp.voxelize(plane, tmp_path / "compact.nxg", res=8, rays_per_voxel=4,
                              storage="compact")
    assert compact.resolution == 8 and "sggx_xx" in compact.channels
    assert (tmp_path / "compact.nxg").stat().st_size < (tmp_path / "full.nxg").stat().st_size
    # sigma_t as half floats: within half an ulp of binary16 (2^-11 relative).
    np.testing.assert_allclose(compact.dense(), full.dense(), rtol=2.0 ** -11, atol=0)
    report = nonexp.run(["voxelize", plane, "--res", 8, "-o", tmp_path / "b.nxg"])
    assert "occupied voxels" in report and "resolution       8^3" in report
    assert "Voxelize the surface" in nonexp.run(["voxelize", "--help"])


def test_errors_carry_the_binarys_message_and_leave_nothing(plane, tmp_path):
    out = tmp_path / "g.nxg"
    with pytest.raises(nonexp.UsageError, match="missing.obj") as e:
        nonexp.voxelize(tmp_path / "missing.obj", out)
    assert e.value.status == 2 and isinstance(e.value, ValueError)
    with pytest.raises(nonexp.UsageError, match=r"--res 9999 is outside 1..=256"):
        nonexp.voxelize(plane, out, res=9999)
    with pytest.raises(nonexp.UsageError, match="no-such-flag"):
        nonexp.voxelize(plane, out, no_such_flag=True)
    assert not out.exists()
    before = Path(plane).read_bytes()
    with pytest.raises(nonexp.UsageError):
        nonexp.voxelize(plane, plane)
    assert Path(plane).read_bytes() == before


def test_fit_writes_the_fitted_grid_and_its_summary(plane, tmp_path):
    voxelized = tmp_path / "v.nxg"
    nonexp.voxelize(plane, voxelized, res=8, rays_per_voxel=8)
    summary = tmp_path / "fit.json"
    fitted = nonexp.fit(voxelized, plane, tmp_path / "f.nxg", model="nonexp", epochs=2,
                        heldout=64, summary=summary)
    assert fitted.occupied_voxels == nonexp.Grid.open(voxelized).occupied_voxels
    gamma = fitted.dense("gamma")[fitted.dense() > 0]
    assert gamma.min() >= 0 and gamma.max() <= 1 and gamma.min() < 1  # no longer all exponential
    import json
    assert json.loads(summary.read_text())["model"] == "nonexp"
    with pytest.raises(nonexp.UsageError, match="model"):
        nonexp.fit(voxelized, plane, tmp_path / "g.nxg", model="bogus")


def test_render_returns_the_image_it_writes(tmp_path):
    grid = tmp_path / "block.nxg"
    write_constant_grid(grid, 4, sigma=2.0, gamma=0.5, origin=(-2.0, -2.0, -2.0))
    env = (0.25, 0.5, 1.0)
    out = tmp_path / "r.exr"
    image = nonexp.render(grid, out, res=(40, 30), spp=4, no_sun=True, env=env, max_depth=1)
    assert image.shape == (30, 40, 3) and image.dtype == np.float32
    assert out.is_file() and out.with_suffix(".png").is_file()
    # max_depth 1: emitters seen directly. A ray that misses the block sees the environment
    # exactly; one through it, env * T. The corners of the default frame miss the block.
    np.testing.assert_array_equal(image[0, 0], np.float32(env))
    assert (image <= np.float32(env) + 1e-6).all() and (image < 0.5 * np.float32(env)).any()
    again = nonexp.render(grid, res=(40, 30), spp=4, no_sun=True, env=env, max_depth=1)
    np.testing.assert_array_equal(again, image)  # the image depends only on the seed


def test_render_of_a_white_furnace_is_the_environment(tmp_path):
    """Albedo 1 under a constant environment L and no sun, paths unbounded: every path that
    leaves the grid sees L with weight 1, so every pixel is L in expectation, non-exponential
    transmittance or not; rays that miss the grid see L exactly."""
    grid = tmp_path / "white.nxg"
    write_constant_grid(grid, 4, sigma=3.0, gamma=0.3, origin=(-2.0, -2.0, -2.0), albedo=(1, 1, 1))
    level = 0.7
    image = nonexp.render(grid, res=(24, 18), spp=8, no_sun=True, env=(level,) * 3)
    assert image[0, 0].tolist() == [np.float32(level)] * 3
    inside = image[np.abs(image - np.float32(level)).max(axis=2) > 0]
    assert len(inside) > 20  # the block fills part of the frame; Russian roulette makes noise
    sigma = inside.std() / np.sqrt(inside.size)
    assert abs(inside.mean() - level) < 4 * sigma + 1e-6, (inside.mean(), sigma)
