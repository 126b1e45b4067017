"""nonexp: non-exponential transmittance (Vicini, Jakob and Kaplanyan 2021) on NumPy arrays.

The functions broadcast their arguments as NumPy does and compute in float32 when every array
argument is float32, in float64 otherwise (inputs that are not float are converted). The work
runs in Rust with the interpreter's lock released; no Python loop touches the elements.

- transmittance(tau, gamma)                 the kernel f(tau, gamma)
- optical_depth(t, gamma)                   its inverse f^-1(t, gamma), accurate to a few ulp
- step(t, sigma_dt, gamma)                  one telescoping step
- adjoint_step(t, sigma_dt, gamma, d_t)     its memoryless adjoint
- sample_distance(t_in, u, sigma, gamma, length)   a free-flight distance in one segment
- transmittance_steps(sigmat, gamma)        the official operator's forward pass, [rays, steps]
- transmittance_steps_backward(...)         and its backward pass
- Grid.open(path), Grid.from_dense(sigma_t)  a sparse grid, marched over (N, 6) segments
- voxelize, fit, render, scene, run         the command-line tool's subcommands, in process

The subcommands are the `nonexp` binary's own code: the same checks, the same files written
atomically (all of a command's outputs or none, no input ever overwritten), the same messages.
Keyword arguments are its flags (`rays_per_voxel=16` is `--rays-per-voxel 16`, `True` a bare
flag, `False` or None leaves it out, a tuple is joined by commas); `nonexp <command> --help`
and `run([command, "--help"])` describe them all. Bad arguments or input raise UsageError
(exit status 2 of the binary), other failures CommandError (status 1), with the binary's
message.
"""

from __future__ import annotations

import numpy as _np

from . import _native
from ._native import Grid as _NativeGrid

__all__ = [
    "transmittance",
    "optical_depth",
    "step",
    "adjoint_step",
    "AdjointStep",
    "sample_distance",
    "transmittance_steps",
    "transmittance_steps_backward",
    "Grid",
    "NonexpError",
    "UsageError",
    "CommandError",
    "run",
    "scene",
    "voxelize",
    "fit",
    "render",
]


def _prepare(*arrays):
    """The arguments broadcast together, as contiguous flat arrays of one float type."""
    arrays = [_np.asarray(a) for a in arrays]
    single = all(a.dtype == _np.float32 for a in arrays)
    dtype = _np.float32 if single else _np.float64
    shaped = _np.broadcast_arrays(*arrays)
    shape = shaped[0].shape
    flat = [_np.ascontiguousarray(a, dtype=dtype).reshape(-1) for a in shaped]
    return flat, shape, not single


def _elementwise(native, *arrays):
    flat, shape, double = _prepare(*arrays)
    return native(*flat, double).reshape(shape)


def transmittance(tau, gamma):
    """The transmittance f(tau, gamma) after optical depth tau in transmittance mode gamma
    (0 linear, 1 exponential): g e^-tau + (1 - g) max(0, 1 - tau/2). NaN outside the domain
    (tau >= 0, 0 <= gamma <= 1)."""
    return _elementwise(_native.transmittance, tau, gamma)


def optical_depth(t, gamma):
    """The inverse f^-1(t, gamma): the optical depth at which the transmittance is t. Accurate
    to a few ulp over the whole domain (0 <= t <= 1, 0 <= gamma <= 1; t = 0 gives 2 for
    gamma = 0 and inf otherwise), where five Newton steps are off by up to 63%."""
    return _elementwise(_native.optical_depth, t, gamma)


def step(t, sigma_dt, gamma):
    """One telescoping step: f(f^-1(t, gamma) + sigma_dt, gamma), never above t."""
    return _elementwise(_native.step, t, sigma_dt, gamma)


class AdjointStep(tuple):
    """(t_prev, d_sigma_dt, d_gamma, d_t_prev, lost) of adjoint_step, as arrays."""

    __slots__ = ()
    _fields = ("t_prev", "d_sigma_dt", "d_gamma", "d_t_prev", "lost")

    def __new__(cls, values):
        return super().__new__(cls, values)

    t_prev = property(lambda self: self[0], doc="the transmittance before the step")
    d_sigma_dt = property(lambda self: self[1], doc="dL/d(sigma_dt)")
    d_gamma = property(lambda self: self[2], doc="dL/dgamma")
    d_t_prev = property(lambda self: self[3], doc="dL/dt_prev, to carry to the step before")
    lost = property(lambda self: self[4], doc="where t_prev could not be recovered (NaN there)")


def adjoint_step(t, sigma_dt, gamma, d_t):
    """The memoryless adjoint of step: from the transmittance t after the step, recovers the
    one before by inversion and returns the gradients times the incoming adjoint d_t. Where
    t is 0 or subnormal the state before cannot be recovered: `lost` is true there and the
    other values NaN (recompute the state forward, as transmittance_steps_backward does)."""
    flat, shape, double = _prepare(t, sigma_dt, gamma, d_t)
    values = _native.adjoint_step(*flat, double)
    return AdjointStep(v.reshape(shape) for v in values)


def sample_distance(t_in, u, sigma, gamma, length):
    """The distance into a segment of constant extinction sigma and mode gamma, entered with
    transmittance t_in, at which the transmittance falls to u; NaN where it does not within
    length (or sigma is 0)."""
    return _elementwise(_native.sample_distance, t_in, u, sigma, gamma, length)


def _rays_steps(sigmat, gamma):
    flat, shape, double = _prepare(sigmat, gamma)
    if len(shape) != 2:
        raise ValueError(f"sigmat and gamma must broadcast to [rays, steps], got shape {shape}")
    return flat, shape, double


def transmittance_steps(sigmat, gamma):
    """The official operator's forward pass on CPU: sigmat (the optical depth sigma_t * dt of
    each step) and gamma of shape [rays, steps], in ray order; returns T of the same shape,
    T[r, i] the transmittance after step i of ray r, from T = 1. Each step is the exact
    telescoping update (the official operator inverts with five Newton steps instead)."""
    flat, shape, double = _rays_steps(sigmat, gamma)
    return _native.transmittance_steps(*flat, shape[1], double).reshape(shape)


def transmittance_steps_backward(sigmat, gamma, t_final, grad_t):
    """The backward pass of transmittance_steps by the memoryless adjoint: from each ray's
    final transmittance t_final ([rays], T[:, -1] of the forward pass) and the upstream
    gradient grad_t on every output ([rays, steps]), returns (grad_sigmat, grad_gamma), each
    [rays, steps]. No forward state is stored: earlier states are recovered by inverting the
    steps; a ray whose transmittance was rounded away to 0 is recomputed forward. Gradients are
    exact derivatives, not clamped (the official operator clamps them)."""
    flat, shape, double = _rays_steps(sigmat, gamma)
    dtype = _np.float64 if double else _np.float32
    grad = _np.ascontiguousarray(_np.broadcast_to(_np.asarray(grad_t), shape), dtype=dtype).reshape(-1)
    final = _np.ascontiguousarray(_np.asarray(t_final, dtype=dtype).reshape(-1))
    d_s, d_g, _ = _native.transmittance_steps_backward(flat[0], flat[1], final, grad, shape[1], double)
    return d_s.reshape(shape), d_g.reshape(shape)


def _segments(segments):
    s = _np.ascontiguousarray(segments, dtype=_np.float32)
    if s.ndim != 2 or s.shape[1] != 6:
        raise ValueError(f"segments must have shape (N, 6) (start x, y, z, end x, y, z), got {s.shape}")
    return s.reshape(-1)


class Grid:
    """A sparse grid file, read and validated once; its transmittance and free flights over
    arrays of segments. Errors are OSError (the file cannot be read) or ValueError (it is not
    a valid grid), with the reader's message naming the file and the problem."""

    __slots__ = ("_grid",)

    def __init__(self, native):
        self._grid = native

    @classmethod
    def open(cls, path, grid=None, gamma_grid=None, scale=1.0):
        """Opens a grid file of any supported kind: .nxg; a dense .npy / .vol of sigma_t
        (gamma 1); an OpenVDB .vdb (sigma_t = scale * its density grid, named by `grid` or the
        file's only scalar grid; gamma from `gamma_grid`, else 1)."""
        return cls(_NativeGrid.open(str(path), grid, gamma_grid, scale))

    @classmethod
    def from_dense(cls, sigma_t, gamma=None, origin=(0.0, 0.0, 0.0), voxel_size=None):
        """A grid from a dense (n, n, n) array of sigma_t indexed [z, y, x] (the .npy layout),
        0 where empty, and gamma alike (default 1, exponential), its corner at `origin` and its
        voxels `voxel_size` wide (default 1/n: the unit cube, as .npy files import). Values are
        checked as a grid file's are (ValueError naming the first bad one)."""
        sigma_t = _np.ascontiguousarray(sigma_t, dtype=_np.float32)
        if sigma_t.ndim != 3 or len(set(sigma_t.shape)) != 1:
            raise ValueError(f"sigma_t must be a cube (n, n, n), got shape {sigma_t.shape}")
        if gamma is not None:
            gamma = _np.ascontiguousarray(_np.broadcast_to(_np.asarray(gamma, dtype=_np.float32), sigma_t.shape))
            gamma = gamma.reshape(-1)
        n = sigma_t.shape[0]
        origin = tuple(float(c) for c in origin)
        return cls(_NativeGrid.from_dense(n, sigma_t.reshape(-1), gamma, origin, voxel_size))

    def save(self, path):
        """Writes the grid as a .nxg file, atomically (the old file or the whole new one, never
        a part); never over the file the grid was opened from."""
        self._grid.save(str(path))

    resolution = property(lambda self: self._grid.resolution, doc="voxels per axis")
    origin = property(lambda self: tuple(self._grid.origin), doc="world position of voxel corner (0, 0, 0)")
    voxel_size = property(lambda self: self._grid.voxel_size, doc="world edge length of a voxel")
    occupied_voxels = property(lambda self: self._grid.occupied_voxels, doc="voxels with sigma_t > 0")
    scene_bounds = property(
        lambda self: self._grid.scene_bounds, doc="(lo, hi) of the mesh the grid was made from, or None"
    )

    channels = property(
        lambda self: tuple(self._grid.channels),
        doc="channel names: sigma_t, gamma, then albedo_r.. and sggx_xx.. where the grid has them",
    )

    def dense(self, channel="sigma_t"):
        """Channel `channel` as a float32 (n, n, n) array indexed [z, y, x] (the .npy layout
        `nonexp import` reads and `nonexp export --npy` writes), 0 in empty voxels; a split
        voxel gives its first part's value."""
        n = self.resolution
        return self._grid.dense(channel).reshape(n, n, n)

    def transmittance(self, segments, step=None, exponential=False):
        """T along each row of segments (N, 6): by the exact DDA of the nearest-neighbour field,
        or fixed trilinear steps of `step` voxel lengths; the grid's gamma, or Beer-Lambert
        with exponential=True. Returns float32 [N]."""
        return self._grid.transmittance(_segments(segments), step, exponential)

    def sample(self, segments, u, step=None, exponential=False):
        """Free flights along each row of segments (N, 6) for uniform numbers u [N]: returns
        (distance [N] float32, NaN where the flight leaves the segment; voxel [N, 3] int64,
        -1 there)."""
        u = _np.ascontiguousarray(_np.broadcast_to(_np.asarray(u, dtype=_np.float32), (len(segments),)))
        distance, voxel = self._grid.sample(_segments(segments), u, step, exponential)
        return distance, voxel.reshape(-1, 3)

    def __repr__(self):
        return repr(self._grid)


class NonexpError(Exception):
    """A subcommand failed; the message is the one the binary prints after `error: `, and
    `status` its exit status."""

    def __init__(self, message, status):
        super().__init__(message)
        self.status = status


class UsageError(NonexpError, ValueError):
    """Bad arguments or bad input (the binary's exit status 2): the message names the flag,
    file or value."""


class CommandError(NonexpError, RuntimeError):
    """A runtime failure (the binary's exit status 1), such as an output that cannot be
    written."""


def _flag_value(value):
    if isinstance(value, (tuple, list)):
        return ",".join(str(v) for v in value)
    return str(value)


def _flags(options):
    """Keyword arguments as the binary's flags."""
    args = []
    for key, value in options.items():
        if value is None or value is False:
            continue
        flag = "--" + key.replace("_", "-")
        if value is True:
            args.append(flag)
        else:
            args += [flag, _flag_value(value)]
    return args


def run(args, verbose=False):
    """Runs `nonexp ARGS...` in process (args without the program name, e.g.
    ["voxelize", "m.obj", "-o", "g.nxg"]) and returns its report, the text the binary prints
    on standard output (printed too with verbose=True). Raises UsageError or CommandError.
    A command runs to its end: Ctrl-C raises KeyboardInterrupt once it has returned."""
    import os

    def argument(a):
        return os.fsdecode(a) if isinstance(a, (str, bytes, os.PathLike)) else str(a)

    status, text = _native.run_command([argument(a) for a in args])
    if status == 0:
        if verbose:
            print(text, end="")
        return text
    if status == 2:
        raise UsageError(text, status)
    raise CommandError(text, status)


def scene(name, output, verbose=False, **flags):
    """Writes procedural scene `name` (plane, checkerboards, fractal, city-building, city,
    trees; see `nonexp scene --help`) as OBJ + MTL to `output`; returns the OBJ's path."""
    run(["scene", name, "-o", output] + _flags(flags), verbose)
    return output


def voxelize(mesh, output, verbose=False, **flags):
    """Voxelizes the surface of a triangle mesh (.obj, .gltf, .glb, .ply) into the grid file
    `output` (.nxg), as `nonexp voxelize`: flags res=64, rays_per_voxel=64, seed=1,
    isotropic, split, albedo="visible" or "chords", storage="f32", "compact" or "compact8".
    Returns the written Grid."""
    run(["voxelize", mesh, "-o", output] + _flags(flags), verbose)
    return Grid.open(output)


def fit(grid, mesh, output, model="nonexp", verbose=False, **flags):
    """Fits sigma_t and gamma per voxel of the voxelized `grid` to its `mesh`'s
    transmittance and writes the grid file `output`, as `nonexp fit`: model "nonexp", "exp"
    or "nonexp-split"; flags epochs, batch, seed, march, isotropic, snap_modes, storage,
    appearance ("colour" or "none"), log (a CSV path), summary (a JSON path) and the rest of
    `nonexp fit --help`. Returns the fitted Grid."""
    run(["fit", grid, mesh, "--model", model, "-o", output] + _flags(flags), verbose)
    return Grid.open(output)


def render(scene, output=None, res=(320, 240), verbose=False, **flags):
    """Path-traces a grid (.nxg, .npy, .vol) or a triangle mesh (the reference) with Mitsuba
    3's conventions, as `nonexp render`, and returns the linear RGB image as a float32
    (height, width, 3) array. With `output` (an .exr path) the EXR and its PNG preview are
    written there as the binary writes them; without, they go to a temporary directory that
    is removed. res is (width, height); flags spp=16, seed, max_depth, eye, target, up, fov,
    filter ("box", "gaussian"), sun, sun_irradiance, no_sun, env, exp, march, threads, stats
    and the rest of `nonexp render --help`."""
    import os
    import tempfile

    size = res if isinstance(res, str) else f"{res[0]}x{res[1]}"

    def render_to(path):
        run(["render", scene, "-o", path, "--res", size] + _flags(flags), verbose)
        pixels, height, width = _native.read_exr(os.fspath(path))
        return pixels.reshape(height, width, 3)

    if output is not None:
        return render_to(output)
    with tempfile.TemporaryDirectory(prefix="nonexp-render-") as directory:
        return render_to(os.path.join(directory, "render.exr"))
