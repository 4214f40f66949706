"""Load, validate, render and query ADOBE_nerf_asset glTF neural assets.

numpy in, numpy out; the GIL is released during every computation, so Python threads and
Ray workers run in parallel. Backends: "cpu", "wgpu" or "auto" (wgpu on a hardware GPU or
the adapter NERF_ASSET_ADAPTER names, else the CPU; a device fault under "auto" continues on
the CPU).
"""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Literal, Optional, Sequence, Tuple, Union, overload

import numpy as np
import numpy.typing as npt

__version__: str

Backend = Literal["cpu", "wgpu", "auto"]
StrPath = Union[str, "PathLike[str]"]
Vec3 = Union[Sequence[float], Tuple[float, float, float]]
Shape = Union[int, Sequence[int]]

class NerfAssetError(Exception):
    """Base of every error nerf_asset raises; the message names the file and the field."""

    file: Optional[str]
    """The file the error is about, if any."""
    field: Optional[str]
    """The JSON path of the (first) field at fault, e.g. nodes[0].extensions.ADOBE_nerf_asset.density."""
    problems: List[Dict[str, str]]
    """Every validation error (ValidationError only; empty otherwise), as validate() reports them."""

class FormatError(NerfAssetError):
    """The file cannot be used as an asset: unreadable, not glTF/GLB, no extension node, cannot be written."""

class ValidationError(FormatError):
    """The file was read but validation found errors (`problems` lists every one)."""

class ConventionsError(NerfAssetError):
    """The conventions (or the asset under them) cannot be used."""

class BackendError(NerfAssetError):
    """The backend failed: no adapter, device lost, out of memory, a device limit."""

class CancelledError(BackendError):
    """The work was cancelled before it finished."""

class Asset:
    """One ADOBE_nerf_asset node of an opened .gltf / .glb file."""

    @property
    def path(self) -> Path:
        """The file this asset was opened from."""
    @property
    def node(self) -> int:
        """The glTF node index of this extension node."""
    @property
    def info(self) -> Dict[str, Any]:
        """What `nerf-asset inspect --json` prints for the file."""
    @property
    def warnings(self) -> List[Dict[str, str]]:
        """The load's warnings, as validate() reports problems."""
    @property
    def conventions(self) -> Dict[str, Any]:
        """The conventions this asset runs under (SEMANTICS.md names)."""
    @property
    def fit_report(self) -> Optional[Dict[str, Any]]:
        """The figures of the fit that made this asset (the CLI's --report dict); None for an opened file."""
    def query(
        self,
        points: npt.ArrayLike,
        dirs: Optional[npt.ArrayLike] = None,
        backend: Backend = "auto",
    ) -> Dict[str, npt.NDArray[np.float32]]:
        """Evaluate the network at (N, 3) points (asset frame) and optional (N, 3) directions.

        Returns float32 arrays named as in `nerf-asset query`'s .npz: spatial (N, S),
        sigma (N,), diffuse (N, 3), features (N, F) and, with dirs, vdep (N, V), color (N, 3).
        """
    @overload
    def render(
        self,
        width: int = 800,
        height: int = 800,
        *,
        azim: Optional[float] = None,
        elev: Optional[float] = None,
        dist: Optional[float] = None,
        lookat: Optional[Vec3] = None,
        fov: Optional[float] = None,
        spp: int = 1,
        background: Optional[Vec3] = None,
        exposure: Optional[float] = None,
        gamma: Optional[float] = None,
        color_temperature: Optional[float] = None,
        skip: bool = True,
        unclamped: bool = False,
        depth: Literal[False] = False,
        backend: Backend = "auto",
        pose: Optional[Sequence[Sequence[float]]] = None,
    ) -> npt.NDArray[np.float32]:
        """Render one frame: (H, W, 4) float32 RGBA in [0, 1], as `nerf-asset render` does."""
    @overload
    def render(
        self,
        width: int = 800,
        height: int = 800,
        *,
        azim: Optional[float] = None,
        elev: Optional[float] = None,
        dist: Optional[float] = None,
        lookat: Optional[Vec3] = None,
        fov: Optional[float] = None,
        spp: int = 1,
        background: Optional[Vec3] = None,
        exposure: Optional[float] = None,
        gamma: Optional[float] = None,
        color_temperature: Optional[float] = None,
        skip: bool = True,
        unclamped: bool = False,
        depth: Literal[True],
        backend: Backend = "auto",
        pose: Optional[Sequence[Sequence[float]]] = None,
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Render one frame and its depth: ((H, W, 4) RGBA, (H, W) expected distance)."""
    def bake(
        self,
        density_shape: Optional[Shape] = None,
        distance_shape: Optional[Shape] = None,
        backend: Backend = "auto",
    ) -> "Asset":
        """Recompute the density and distance grids from the network; a new, unsaved Asset."""
    def calibrate(
        self,
        samples: Optional[int] = None,
        seed: Optional[int] = None,
        backend: Backend = "auto",
    ) -> Dict[str, Any]:
        """Rank convention combinations against the density grid (`nerf-asset calibrate --json`)."""
    def mesh(self) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]:
        """The stored coarse mesh: (V, 3) float32 vertices, (F, 3) uint32 faces."""
    def turntable(
        self,
        path: StrPath,
        frames: int = 36,
        *,
        fps: int = 24,
        width: int = 400,
        height: int = 400,
        elev: Optional[float] = None,
        dist: Optional[float] = None,
        lookat: Optional[Vec3] = None,
        fov: Optional[float] = None,
        spp: int = 1,
        background: Optional[Vec3] = None,
        exposure: Optional[float] = None,
        gamma: Optional[float] = None,
        color_temperature: Optional[float] = None,
        skip: bool = True,
        overwrite: bool = False,
        backend: Backend = "auto",
    ) -> None:
        """Render `frames` frames orbiting the azimuth range to .gif, .mp4 or frames_%04d.png; all files appear at the end or none; keeps existing files unless overwrite."""
    def save(self, path: StrPath, overwrite: bool = False) -> None:
        """Write the document (.gltf or .glb by extension); keeps an existing file unless overwrite."""
    def backend_kind(self, backend: Backend = "auto") -> Literal["cpu", "wgpu"]:
        """Which backend `backend` runs this asset on."""

def open(
    path: StrPath,
    node: Optional[int] = None,
    conventions: Optional[Dict[str, Any]] = None,
    threads: Optional[int] = None,
) -> Asset:
    """Open and validate a .gltf / .glb file; `node` is a glTF node index (default: the first extension node)."""

def validate(path: StrPath) -> List[Dict[str, str]]:
    """Every problem in the file (severity, code, path, pointer, message); empty when valid."""

def adapters() -> List[Dict[str, str]]:
    """The GPU adapters wgpu sees."""

def save_png(
    path: StrPath,
    image: npt.ArrayLike,
    bit_depth: Literal[8, 16] = 8,
    overwrite: bool = False,
) -> None:
    """Write (H, W) or (H, W, 1..4) values in [0, 1] as a PNG, quantized as `nerf-asset render` does."""

Progress = Callable[[Dict[str, Any]], Any]

def fit_mesh(
    path: StrPath,
    *,
    preset: Literal["small", "default"] = "small",
    steps: Optional[int] = None,
    seconds: Optional[float] = None,
    seed: int = 0,
    appearance: Literal["unlit", "lit"] = "unlit",
    batch: Optional[int] = None,
    threads: int = 0,
    eval_views: int = 20,
    eval_size: int = 200,
    progress: Optional[Progress] = None,
) -> Asset:
    """Distil a textured mesh (.glb, .gltf, .obj) into an asset as `nerf-asset fit mesh` does; not saved (call save). progress(dict) per step and bake stage; an exception it raises cancels the fit."""

def fit_images(
    transforms: StrPath,
    *,
    test: Optional[StrPath] = None,
    val: Optional[StrPath] = None,
    views: int = 0,
    preset: Literal["small", "default"] = "small",
    steps: Optional[int] = None,
    seconds: Optional[float] = None,
    seed: int = 0,
    background: Literal["white", "black", "random"] = "white",
    threads: int = 0,
    progress: Optional[Progress] = None,
) -> Asset:
    """Train an asset on posed images (transforms.json) as `nerf-asset fit images` does; not saved (call save). progress(dict) per step and bake stage; an exception it raises cancels the fit."""
