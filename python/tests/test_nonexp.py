"""The Python bindings against independent references: mpmath at 50 digits for the kernel, its
inverse, the step and free flights; NumPy re-implementations for the [rays, steps] operator;
central finite differences for its backward pass; a grid file written here from the format
document (docs/grid-format.md), not by the Rust writer, for Grid."""

import struct
import sys
import zlib
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest

import nonexp

mp.mp.dps = 50

# Sweeps with the hard corners: gamma at and near 0 and 1, transmittance near 1, tiny, at the
# kink y = gamma e^-2, and zero.
GAMMAS = [0.0, 1e-9, 1e-4, 0.05, 0.134, 0.3, 0.5, 0.7, 0.9, 1 - 1e-6, 1 - 1e-9, 1.0]
TRANSMITTANCES = [1.0, 1 - 1e-12, 1 - 1e-6, 0.999, 0.9, 0.5, 0.2, 1e-3, 1.06e-3, 1e-7, 1e-20, 1e-300, 0.0]


def f_mp(tau, g):
    tau, g = mp.mpf(float(tau)) if not isinstance(tau, mp.mpf) else tau, mp.mpf(float(g))
    return g * mp.exp(-tau) + (1 - g) * max(mp.mpf(0), 1 - tau / 2)


def f_inverse_mp(y, g):
    """tau with f(tau, g) = y, by bisection at 50 digits (f decreases in tau)."""
    y = y if isinstance(y, mp.mpf) else mp.mpf(float(y))
    g = mp.mpf(float(g))
    if y == 0:
        return mp.mpf(2) if g == 0 else mp.inf
    lo, hi = mp.mpf(0), mp.mpf(1)
    while f_mp(hi, g) > y:
        hi *= 2
    for _ in range(400):
        mid = (lo + hi) / 2
        if f_mp(mid, g) > y:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def ulps(a, b, dtype):
    """|a - b| in ulps of b in dtype (b exact)."""
    b_rounded = dtype(float(b))
    spacing = np.spacing(np.abs(b_rounded)) if b_rounded != 0 else np.finfo(dtype).smallest_subnormal
    return float(abs(mp.mpf(float(a)) - b) / mp.mpf(float(spacing)))


def test_kernel_matches_the_closed_form():
    taus = [0.0, 1e-12, 1e-3, 0.5, 1.0, 1.999, 2.0, 2.5, 10.0, 700.0]
    worst = 0.0
    for dtype in (np.float64, np.float32):
        tau, g = np.meshgrid(np.array(taus, dtype), np.array(GAMMAS, dtype))
        out = nonexp.transmittance(tau, g)
        assert out.dtype == dtype and out.shape == tau.shape
        for t, gg, o in zip(tau.ravel(), g.ravel(), out.ravel()):
            e = ulps(o, f_mp(t, gg), dtype)
            worst = max(worst, e) if dtype == np.float64 else worst
            assert e <= 4, (dtype, t, gg, o)
    assert worst <= 4


def test_inverse_is_accurate_over_the_hard_corners():
    for dtype, bound in ((np.float64, 8), (np.float32, 4)):
        y, g = np.meshgrid(np.array(TRANSMITTANCES, dtype), np.array(GAMMAS, dtype))
        out = nonexp.optical_depth(y, g)
        assert out.dtype == dtype
        for yy, gg, o in zip(y.ravel(), g.ravel(), out.ravel()):
            exact = f_inverse_mp(yy, gg)
            if exact == mp.inf:
                assert o == np.inf, (yy, gg, o)
                continue
            if exact < 1e-100:  # tau = 0 (y = 1): the bisection's last interval
                assert o == 0.0, (yy, gg, o)
                continue
            if exact > np.finfo(dtype).max:
                continue
            assert ulps(o, exact, dtype) <= bound, (dtype, yy, gg, o, exact)


def newton5(y, g):
    """Five Newton steps on f(tau) = y from the start tau = -ln y (exact for g = 1), the kind
    of inverse the official operator uses; float32 throughout."""
    y, g = np.float32(y), np.float32(g)
    tau = np.float32(-np.log(y))
    for _ in range(5):
        lin = np.float32(1) - tau / np.float32(2)
        f = g * np.exp(-tau) + (np.float32(1) - g) * max(lin, np.float32(0))
        df = -g * np.exp(-tau) - ((np.float32(1) - g) / np.float32(2) if lin > 0 else np.float32(0))
        tau = np.float32(tau - (f - y) / df)
    return tau


def test_where_five_newton_steps_go_wrong_the_inverse_does_not():
    """The documented difference from the official operator's inverse: at y = 1e-7, g = 0.05
    five Newton steps are far off; ours is within ulps of the 50-digit root."""
    y, g = 1e-7, 0.05
    exact = f_inverse_mp(y, g)
    newton = newton5(y, g)
    ours = nonexp.optical_depth(np.float32(y), np.float32(g))
    assert abs(float(newton) - float(exact)) / float(exact) > 0.01
    assert ulps(ours, exact, np.float32) <= 4


def test_step_is_the_telescoping_update():
    rng = np.random.default_rng(1)
    t = rng.uniform(0, 1, 200)
    s = rng.exponential(0.7, 200)
    g = rng.choice(GAMMAS, 200)
    out = nonexp.step(t, s, g)
    for tt, ss, gg, o in zip(t, s, g, out):
        exact = f_mp(f_inverse_mp(tt, gg) + mp.mpf(ss), gg)
        assert abs(mp.mpf(float(o)) - exact) <= 1e-14 + 1e-13 * exact, (tt, ss, gg, o)
        assert o <= tt


def test_broadcasting_and_dtypes():
    t = np.float32(0.9)
    s = np.linspace(0, 1, 5, dtype=np.float32).reshape(5, 1)
    g = np.array([0.0, 0.5, 1.0], np.float32)
    out = nonexp.step(t, s, g)
    assert out.shape == (5, 3) and out.dtype == np.float32
    mixed = nonexp.step(t, s.astype(np.float64), g)
    assert mixed.dtype == np.float64
    np.testing.assert_allclose(mixed, out, rtol=1e-6)
    assert nonexp.transmittance(0.5, 0.5).shape == ()
    with pytest.raises(ValueError):
        nonexp.step(np.ones(3), np.ones(4), 0.5)


def test_out_of_domain_is_nan():
    assert np.isnan(nonexp.transmittance(-1.0, 0.5))
    assert np.isnan(nonexp.optical_depth(1.5, 0.5))
    assert np.isnan(nonexp.step(0.5, -1.0, 0.5))


def test_free_flights_land_where_the_transmittance_is_u():
    rng = np.random.default_rng(2)
    t_in = rng.uniform(0.2, 1, 100)
    u = t_in * rng.uniform(0.05, 0.95, 100)
    sigma = rng.uniform(0.5, 4, 100)
    g = rng.uniform(0, 1, 100)
    d = nonexp.sample_distance(t_in, u, sigma, g, 1e6)
    for ti, uu, ss, gg, dd in zip(t_in, u, sigma, g, d):
        exact = (f_inverse_mp(uu, gg) - f_inverse_mp(ti, gg)) / mp.mpf(ss)
        assert abs(mp.mpf(float(dd)) - exact) <= 1e-12 * (1 + exact), (ti, uu, ss, gg, dd)
    # Not within the segment, and empty space: NaN.
    assert np.isnan(nonexp.sample_distance(0.9, 0.1, 1.0, 0.5, 0.01))
    assert np.isnan(nonexp.sample_distance(0.9, 0.1, 0.0, 0.5, 10.0))


def reference_steps(sigmat, gamma):
    """The forward pass at 50 digits, one step at a time."""
    out = np.zeros(sigmat.shape)
    for r in range(sigmat.shape[0]):
        t = mp.mpf(1)
        for i in range(sigmat.shape[1]):
            g = mp.mpf(float(gamma[r, i]))
            t = f_mp(f_inverse_mp(t, g) + mp.mpf(float(sigmat[r, i])), g) if t > 0 else mp.mpf(0)
            out[r, i] = float(t)
    return out


def operator_inputs(rays=6, steps=9, seed=3):
    rng = np.random.default_rng(seed)
    sigmat = rng.exponential(0.3, (rays, steps))
    gamma = rng.uniform(0, 1, (rays, steps))
    gamma[0, :] = 1.0  # Beer-Lambert
    gamma[1, :] = 0.0  # linear, reaching T = 0 inside its fifth step (not at a step's end)
    sigmat[1, :] = 0.45
    gamma[2, ::2] = 0.0
    return sigmat, gamma


def test_transmittance_steps_is_the_forward_pass():
    sigmat, gamma = operator_inputs()
    t = nonexp.transmittance_steps(sigmat, gamma)
    assert t.shape == sigmat.shape
    np.testing.assert_allclose(t, reference_steps(sigmat, gamma), rtol=1e-13, atol=1e-15)
    # Beer-Lambert rows are exp(-cumsum), linear rows max(0, 1 - cumsum / 2).
    np.testing.assert_allclose(t[0], np.exp(-np.cumsum(sigmat[0])), rtol=1e-14)
    np.testing.assert_allclose(t[1], np.maximum(0, 1 - np.cumsum(sigmat[1]) / 2), atol=1e-15)
    assert (np.diff(t, axis=1) <= 0).all(), "a step added light"
    t32 = nonexp.transmittance_steps(sigmat.astype(np.float32), gamma.astype(np.float32))
    assert t32.dtype == np.float32
    np.testing.assert_allclose(t32, t, rtol=2e-6, atol=1e-7)
    with pytest.raises(ValueError):
        nonexp.transmittance_steps(np.ones(4), np.ones(4))


def test_backward_matches_finite_differences():
    sigmat, gamma = operator_inputs()
    rng = np.random.default_rng(4)
    weights = rng.normal(size=sigmat.shape)
    t = nonexp.transmittance_steps(sigmat, gamma)
    d_s, d_g = nonexp.transmittance_steps_backward(sigmat, gamma, t[:, -1], weights)
    loss = lambda s, g: float((weights * nonexp.transmittance_steps(s, g)).sum())
    h = 1e-6
    for r in range(sigmat.shape[0]):
        for i in range(sigmat.shape[1]):
            e = np.zeros_like(sigmat)
            e[r, i] = h
            fd_s = (loss(sigmat + e, gamma) - loss(sigmat - e, gamma)) / (2 * h)
            assert abs(d_s[r, i] - fd_s) <= 1e-6 * (1 + abs(fd_s)), (r, i, d_s[r, i], fd_s)
            if 2 * h < gamma[r, i] < 1 - 2 * h:
                fd_g = (loss(sigmat, gamma + e) - loss(sigmat, gamma - e)) / (2 * h)
                assert abs(d_g[r, i] - fd_g) <= 1e-6 * (1 + abs(fd_g)), (r, i, d_g[r, i], fd_g)


def test_backward_needs_no_stored_states_except_where_they_were_rounded_away():
    """The linear row reaches T = 0: its reverse pass cannot invert from 0 and recomputes; the
    result equals the reverse pass over stored states (NumPy, from the forward outputs)."""
    sigmat, gamma = operator_inputs()
    t = nonexp.transmittance_steps(sigmat, gamma)
    assert t[1, -1] == 0.0
    grad = np.ones_like(t)
    d_s, d_g = nonexp.transmittance_steps_backward(sigmat, gamma, t[:, -1], grad)
    flat = [np.ascontiguousarray(a).reshape(-1) for a in (sigmat, gamma, t[:, -1], grad)]
    _, _, recomputed = nonexp._native.transmittance_steps_backward(*flat, sigmat.shape[1], True)
    assert recomputed >= 1
    # Linear mode by hand: T_i = max(0, 1 - S_i / 2), dT_j/dsigma_i = -1/2 while T_j > 0 and
    # i <= j; the step that reaches 0 exactly has slope -1/2 too only where T was positive after.
    cumulative = np.cumsum(sigmat[1])
    alive = (1 - cumulative / 2) > 0
    expected = np.array([-0.5 * alive[i:].sum() for i in range(len(alive))])
    np.testing.assert_allclose(d_s[1], expected, atol=1e-12)


def test_adjoint_step_recovers_and_says_where_it_cannot():
    t0, s, g = np.array([0.8, 0.3, 0.5]), np.array([0.4, 1.0, 0.2]), np.array([0.3, 0.0, 1.0])
    t1 = nonexp.step(t0, s, g)
    back = nonexp.adjoint_step(t1, s, g, 1.0)
    assert list(back.lost) == [False, True, False]
    np.testing.assert_allclose(back.t_prev[[0, 2]], t0[[0, 2]], rtol=1e-13)
    assert np.isnan(back.d_sigma_dt[1])
    h = 1e-6
    fd = (nonexp.step(t0, s + h, g) - nonexp.step(t0, s - h, g)) / (2 * h)
    np.testing.assert_allclose(back.d_sigma_dt[[0, 2]], fd[[0, 2]], rtol=1e-6)


def write_constant_grid(path, n, sigma, gamma, origin=(0.0, 0.0, 0.0), voxel=1.0, albedo=None):
    """A grid file with every voxel of an n^3 grid (n <= 8: one brick) occupied, written from
    docs/grid-format.md: header, brick table, one brick record, constant channels (albedo
    r, g, b too when given), CRC-32."""
    assert 1 <= n <= 8
    row = (1 << n) - 1
    slice_mask = sum(row << (8 * y) for y in range(n))
    masks = [slice_mask if z < n else 0 for z in range(8)]
    occupied = n ** 3
    colour = [] if albedo is None else list(albedo)
    header = struct.pack("<8sI2I4f5I8x", b"NONEXPG\0", 1, n, 1, *origin, voxel, occupied, 1,
                         2 + len(colour), 0, 0)
    table = struct.pack("<I", 0)
    prefix = [n * n * min(z, n) for z in range(8)]
    record = struct.pack("<8QI8H", *masks, 0, *prefix)
    channels = struct.pack("<IIf", 0, 0, sigma) + struct.pack("<IIf", 1, 0, gamma)
    channels += b"".join(struct.pack("<IIf", 2 + c, 0, a) for c, a in enumerate(colour))
    body = header + table + record + channels
    path.write_bytes(body + struct.pack("<I", zlib.crc32(body)))


def test_grid_marches_a_slab_as_the_closed_form(tmp_path):
    path = tmp_path / "block.nxg"
    write_constant_grid(path, 4, sigma=0.3, gamma=0.4, origin=(-2.0, -2.0, -2.0), voxel=1.0)
    grid = nonexp.Grid.open(path)
    assert (grid.resolution, grid.occupied_voxels, grid.voxel_size) == (4, 64, 1.0)
    assert grid.origin == (-2.0, -2.0, -2.0) and grid.scene_bounds is None
    # Along x through the box: 4 units inside; partly inside; missing it.
    segments = np.array([
        [-5, 0.5, 0.5, 5, 0.5, 0.5],
        [-5, -1.5, 1.2, 0.5, -1.5, 1.2],
        [-5, 3.0, 0.0, 5, 3.0, 0.0],
    ], np.float32)
    for step, tol in ((None, 2e-6), (0.25, 2e-6)):
        t = grid.transmittance(segments, step=step)
        assert t.dtype == np.float32 and t.shape == (3,)
        inside = [4.0, 2.5, 0.0]
        for got, length in zip(t, inside):
            assert abs(got - float(f_mp(0.3 * length, 0.4))) <= tol, (step, got, length)
    t_exp = grid.transmittance(segments, exponential=True)
    np.testing.assert_allclose(t_exp, np.exp(-0.3 * np.array([4.0, 2.5, 0.0])), rtol=2e-6)
    # Free flights: where f(0.3 x, 0.4) = u, from the box's face at x = -2.
    u = np.array([0.9, 0.95, 0.5], np.float32)
    distance, voxel = grid.sample(segments, u)
    expected = 3.0 + float(f_inverse_mp(0.9, 0.4)) / 0.3
    assert abs(distance[0] - expected) <= 1e-4 * expected, (distance[0], expected)
    assert np.isnan(distance[2]) and list(voxel[2]) == [-1, -1, -1]
    assert voxel.shape == (3, 3)


def test_grid_errors_name_the_file(tmp_path):
    with pytest.raises(OSError, match="missing.nxg"):
        nonexp.Grid.open(tmp_path / "missing.nxg")
    bad = tmp_path / "bad.nxg"
    bad.write_bytes(b"not a grid at all, just bytes")
    with pytest.raises(ValueError, match="bad.nxg"):
        nonexp.Grid.open(bad)
    write_constant_grid(tmp_path / "ok.nxg", 2, 1.0, 1.0)
    grid = nonexp.Grid.open(tmp_path / "ok.nxg")
    with pytest.raises(ValueError, match=r"\(N, 6\)"):
        grid.transmittance(np.zeros((3, 5)))
    with pytest.raises(ValueError, match="step"):
        grid.transmittance(np.zeros((1, 6)), step=-1.0)


def test_grid_opens_a_dense_numpy_volume(tmp_path):
    """A .npy of sigma_t (written by NumPy) opens as the unit cube with gamma = 1."""
    path = tmp_path / "fog.npy"
    np.save(path, np.full((4, 4, 4), 3.0, np.float32))
    grid = nonexp.Grid.open(path)
    assert (grid.resolution, grid.occupied_voxels, grid.voxel_size) == (4, 64, 0.25)
    t = grid.transmittance(np.array([[-1, 0.5, 0.5, 2, 0.5, 0.5]], np.float32))
    assert abs(t[0] - np.exp(-3.0)) <= 2e-6
    bad = tmp_path / "bad.npy"
    bad.write_bytes(b"\x93NUMPY\x01\x00garbage")
    with pytest.raises(ValueError, match="bad.npy"):
        nonexp.Grid.open(bad)


def test_grid_from_a_dense_array_marches_saves_and_refuses_bad_values(tmp_path):
    sigma = np.full((4, 4, 4), 0.3, np.float32)
    gamma = np.full((4, 4, 4), 0.4, np.float32)
    sigma[3, 3, 3] = 0.0  # [z, y, x]: voxel (3, 3, 3) is empty
    grid = nonexp.Grid.from_dense(sigma, gamma, origin=(-2.0, -2.0, -2.0), voxel_size=1.0)
    assert (grid.resolution, grid.occupied_voxels, grid.origin) == (4, 63, (-2.0, -2.0, -2.0))
    t = grid.transmittance(np.array([[-5, 0.5, 0.5, 5, 0.5, 0.5]], np.float32))
    assert abs(t[0] - float(f_mp(0.3 * 4.0, 0.4))) <= 2e-6
    np.testing.assert_array_equal(grid.dense("gamma"), np.where(sigma > 0, gamma, 0))
    unit = nonexp.Grid.from_dense(np.ones((2, 2, 2)))
    assert (unit.voxel_size, unit.channels) == (0.5, ("sigma_t", "gamma"))

    path = tmp_path / "block.nxg"
    grid.save(path)
    reopened = nonexp.Grid.open(path)
    np.testing.assert_array_equal(reopened.dense(), sigma)
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))
    import read_grid  # the format document's reader
    np.testing.assert_array_equal(read_grid.dense(read_grid.read_grid(path), "gamma"),
                                  np.where(sigma > 0, gamma, 0))
    before = path.read_bytes()
    with pytest.raises(ValueError, match="refusing to overwrite the input file"):
        reopened.save(path)
    with pytest.raises(ValueError, match="refusing to overwrite"):
        reopened.save(tmp_path / "." / "block.nxg")
    assert path.read_bytes() == before
    with pytest.raises(ValueError, match=r"\.nxg"):
        grid.save(tmp_path / "block.txt")

    bad = sigma.copy()
    bad[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match="sigma_t"):
        nonexp.Grid.from_dense(bad)
    with pytest.raises(ValueError, match="gamma"):
        nonexp.Grid.from_dense(sigma, np.full((4, 4, 4), 1.5))
    with pytest.raises(ValueError, match="cube"):
        nonexp.Grid.from_dense(np.ones((4, 4, 5)))
    with pytest.raises(ValueError, match="placement|voxel size|finite"):
        nonexp.Grid.from_dense(sigma, voxel_size=-1.0)
