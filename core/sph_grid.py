"""The regular grid particles are resampled onto.

Voxel (i, j, k)'s sample sits at ``origin + (i, j, k) * spacing`` (world
units) and its cell is that point +- spacing / 2, the same convention as
``Volume``. For bounds ``[lo, hi]`` the cells tile ``[lo, lo + shape *
spacing]``, which covers ``hi``: ``origin = lo + spacing / 2``. With
``resolution = N`` the spacing is the longest side of the bounds over N
(cubic voxels); with ``voxel_size`` it is that value (one, or one per axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError
from .particles import Particles
from .readers.input_checks import check_allocation
from .sph_kernels import SUPPORT
from .volume import affine_from_voxel_size


@dataclass(frozen=True)
class ResampleGrid:
    """origin : (3,) world position of voxel (0, 0, 0)'s sample; spacing : (3,) world size of a voxel."""

    origin: tuple[float, float, float]
    spacing: tuple[float, float, float]
    shape: tuple[int, int, int]

    @property
    def index_to_world(self) -> np.ndarray:
        return affine_from_voxel_size(self.spacing, self.origin)

    @property
    def voxel_volume(self) -> float:
        return float(np.prod(self.spacing))

    def to_index(self, points) -> np.ndarray:
        """(N, 3) world points as fractional voxel indices (voxel centres at integers)."""
        return (np.asarray(points, dtype=np.float64) - np.asarray(self.origin)) / np.asarray(self.spacing)

    def level(self, level: int) -> ResampleGrid:
        """The grid 2^level times coarser: coarse cell I covers fine cells [2^L I, 2^L (I + 1))."""
        if level == 0:
            return self
        r = 2**level
        spacing = tuple(s * r for s in self.spacing)
        origin = tuple(o + (r - 1) * 0.5 * s for o, s in zip(self.origin, self.spacing, strict=True))
        shape = tuple(max(1, math.ceil(n / r)) for n in self.shape)
        return ResampleGrid(origin, spacing, shape)


def support_bounds(particles: Particles) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): the box that holds every particle's whole kernel support."""
    h = particles.smoothing_lengths if particles.smoothing_lengths is not None else np.zeros(particles.count)
    reach = SUPPORT * h[:, None]
    return (particles.positions - reach).min(axis=0), (particles.positions + reach).max(axis=0)


def parse_bounds(text: str) -> tuple[np.ndarray, np.ndarray]:
    """'x0,y0,z0,x1,y1,z1' -> (lo, hi)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 6:
        raise VolVizError(f"bounds must be six numbers x0,y0,z0,x1,y1,z1, got {text!r}", element="bounds")
    return np.array(values[:3]), np.array(values[3:])


def make_grid(lo, hi, *, resolution: int | None = None, voxel_size=None, dense: bool = True) -> ResampleGrid:
    """The grid over [lo, hi] at ``resolution`` voxels along the longest side, or at ``voxel_size``;
    refused where it has more voxels than VolViz holds or, ``dense``, where its float32 array
    cannot be allocated now (an out-of-core deposit holds it a tile at a time)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise VolVizError("bounds must be six finite numbers", element="bounds")
    if np.any(hi < lo):
        raise VolVizError(f"bounds have max < min ({lo.tolist()} .. {hi.tolist()})", element="bounds")
    if (resolution is None) == (voxel_size is None):
        raise VolVizError("give either a resolution or a voxel size", element="grid")
    extent = hi - lo
    if voxel_size is not None:
        spacing = np.broadcast_to(np.asarray(voxel_size, dtype=np.float64), (3,)).copy()
        if not np.all(np.isfinite(spacing)) or np.any(spacing <= 0):
            raise VolVizError(f"voxel size must be > 0, got {spacing.tolist()}", element="voxel size")
    else:
        if int(resolution) < 1:
            raise VolVizError(f"resolution must be >= 1, got {resolution}", element="resolution")
        if extent.max() <= 0:
            raise VolVizError(
                "the bounds have zero size (one particle with h = 0?): give a voxel size or bounds", element="bounds"
            )
        spacing = np.full(3, extent.max() / int(resolution))
    # A tolerance so that an extent of exactly N voxels gives N, not N + 1.
    shape = np.maximum(1, np.ceil(extent / spacing - 1e-9)).astype(int)
    check_allocation(tuple(int(n) for n in shape), None, "grid", bytes_per_voxel=None if dense else 0)
    return ResampleGrid(tuple(lo + 0.5 * spacing), tuple(spacing), tuple(int(n) for n in shape))


def grid_record(grid: ResampleGrid) -> dict:
    """The grid as JSON values (a resampled volume records it to add fields later)."""
    return {"origin": list(grid.origin), "spacing": list(grid.spacing), "shape": list(grid.shape)}


def grid_of_record(record: dict) -> ResampleGrid:
    """The grid a ``grid_record`` holds."""
    return ResampleGrid(tuple(record["origin"]), tuple(record["spacing"]), tuple(record["shape"]))


@dataclass
class ResampleResult:
    """What a particle or mesh pipeline returns: the volumes (one per field, on ``grid``),
    the resampling report, the readers' notes and the seconds per stage; the import
    sets ``vdb_path`` and ``object_names``. ``vectors``: the vector fields resampled
    (``VectorVolume``, on the same grid; each one's magnitude is among ``volumes``)."""

    volumes: list
    report: object
    grid: ResampleGrid
    notes: list
    timings: dict
    vdb_path: object = None
    object_names: list = field(default_factory=list)
    vectors: list = field(default_factory=list)
