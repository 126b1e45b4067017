"""Type stubs of nonexp: arrays in, arrays out (float32 when every array argument is float32,
float64 otherwise); see the module docstring for the contracts."""

from os import PathLike
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

ArrayLike = npt.ArrayLike
Floats = npt.NDArray[np.floating]
Path = Union[str, PathLike]

def transmittance(tau: ArrayLike, gamma: ArrayLike) -> Floats: ...
def optical_depth(t: ArrayLike, gamma: ArrayLike) -> Floats: ...
def step(t: ArrayLike, sigma_dt: ArrayLike, gamma: ArrayLike) -> Floats: ...

class AdjointStep(Tuple[Floats, Floats, Floats, Floats, npt.NDArray[np.bool_]]):
    @property
    def t_prev(self) -> Floats: ...
    @property
    def d_sigma_dt(self) -> Floats: ...
    @property
    def d_gamma(self) -> Floats: ...
    @property
    def d_t_prev(self) -> Floats: ...
    @property
    def lost(self) -> npt.NDArray[np.bool_]: ...

def adjoint_step(t: ArrayLike, sigma_dt: ArrayLike, gamma: ArrayLike, d_t: ArrayLike) -> AdjointStep: ...
def sample_distance(
    t_in: ArrayLike, u: ArrayLike, sigma: ArrayLike, gamma: ArrayLike, length: ArrayLike
) -> Floats: ...
def transmittance_steps(sigmat: ArrayLike, gamma: ArrayLike) -> Floats: ...
def transmittance_steps_backward(
    sigmat: ArrayLike, gamma: ArrayLike, t_final: ArrayLike, grad_t: ArrayLike
) -> Tuple[Floats, Floats]: ...

class Grid:
    @classmethod
    def open(
        cls,
        path: Union[str, PathLike],
        grid: Optional[str] = None,
        gamma_grid: Optional[str] = None,
        scale: float = 1.0,
    ) -> "Grid": ...
    @classmethod
    def from_dense(
        cls,
        sigma_t: ArrayLike,
        gamma: Optional[ArrayLike] = None,
        origin: Tuple[float, float, float] = (0.0, 0.0, 0.0),
        voxel_size: Optional[float] = None,
    ) -> "Grid": ...
    def save(self, path: Path) -> None: ...
    @property
    def resolution(self) -> int: ...
    @property
    def origin(self) -> Tuple[float, float, float]: ...
    @property
    def voxel_size(self) -> float: ...
    @property
    def occupied_voxels(self) -> int: ...
    @property
    def scene_bounds(
        self,
    ) -> Optional[Tuple[Tuple[float, float, float], Tuple[float, float, float]]]: ...
    @property
    def channels(self) -> Tuple[str, ...]: ...
    def dense(self, channel: str = "sigma_t") -> npt.NDArray[np.float32]: ...
    def transmittance(
        self, segments: ArrayLike, step: Optional[float] = None, exponential: bool = False
    ) -> npt.NDArray[np.float32]: ...
    def sample(
        self, segments: ArrayLike, u: ArrayLike, step: Optional[float] = None, exponential: bool = False
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.int64]]: ...

class NonexpError(Exception):
    status: int
    def __init__(self, message: str, status: int) -> None: ...

class UsageError(NonexpError, ValueError): ...
class CommandError(NonexpError, RuntimeError): ...

def run(args: Sequence[Union[Path, int, float]], verbose: bool = False) -> str: ...
def scene(name: str, output: Path, verbose: bool = False, **flags: Any) -> Path: ...
def voxelize(
    mesh: Path,
    output: Path,
    verbose: bool = False,
    *,
    res: int = 64,
    rays_per_voxel: int = 64,
    seed: int = 1,
    isotropic: bool = False,
    split: bool = False,
    albedo: str = "visible",
    storage: str = "f32",
) -> Grid: ...
def fit(
    grid: Path,
    mesh: Path,
    output: Path,
    model: str = "nonexp",
    verbose: bool = False,
    **flags: Any,
) -> Grid: ...
def render(
    scene: Path,
    output: Optional[Path] = None,
    res: Union[Tuple[int, int], str] = (320, 240),
    verbose: bool = False,
    **flags: Any,
) -> npt.NDArray[np.float32]: ...
