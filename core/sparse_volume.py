"""Sparse volumes: a large box held as the bricks where the field is not its background.

A VDB cloud from Houdini may fill a few per cent of a 2048^3 extent: densified over its
active box it is 32 GiB, held as bricks it is the size of its cloud. The box is cut into
bricks of BRICK^3 voxels, aligned at its first voxel (brick b holds voxels BRICK b ..
BRICK b + BRICK - 1 along each axis). A brick is stored with the first voxel of the next
brick along each axis (STORED = BRICK + 1 voxels a side): a trilinear sample at index
position x, clamped to [0, n - 1] as a clamped texture reads it, reads voxels floor(x)
and floor(x) + 1, both inside the stored brick of floor(x / BRICK). A brick none of whose
stored voxels differ from the background is absent, and every sample in it is exactly
the background: the sparse draw equals the dense one.

On the GPU the stored bricks sit side by side in an atlas (one 3D texture) and an index
(one texel per brick: its slot in the atlas, or -1 for an absent brick) maps a position
to its brick (``gpu_shaders/raymarch_frag.glsl``, the SPARSE variant).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .empty_space import BRICK
from .errors import VolVizError
from .progress import run_steps
from .volume import GridStats, Volume, first_nonfinite_index, unit_box_matrix

STORED = BRICK + 1  # voxels a stored brick holds along each axis
ABSENT = -1.0  # the index of a brick that is not stored


def brick_grid(shape) -> tuple[int, int, int]:
    """Bricks along each axis of a box of ``shape`` voxels."""
    return tuple(int(math.ceil(int(n) / BRICK)) for n in shape)


def stored_blocks(slab: np.ndarray) -> np.ndarray:
    """(by, bz, STORED, STORED, STORED) view of the stored bricks of one layer of bricks:
    ``slab`` holds voxels BRICK bx .. BRICK bx + BRICK along x and the whole box (and one
    voxel past it, rounded up to whole bricks) along y and z, shape (STORED, BRICK by + 1,
    BRICK bz + 1). The windows overlap (the shared apron planes): no copy."""
    sx, sy, sz = slab.strides
    by, bz = (slab.shape[1] - 1) // BRICK, (slab.shape[2] - 1) // BRICK
    return np.lib.stride_tricks.as_strided(
        slab, shape=(by, bz, STORED, STORED, STORED), strides=(BRICK * sy, BRICK * sz, sx, sy, sz), writeable=False
    )


def slab_shape(shape) -> tuple[int, int, int]:
    """The shape of the slabs ``stored_blocks`` takes for a box of ``shape`` voxels."""
    _bx, by, bz = brick_grid(shape)
    return (STORED, BRICK * by + 1, BRICK * bz + 1)


def stored_windows(slab: np.ndarray, background: float = 0.0) -> np.ndarray:
    """(by, bz) bool: which bricks of one layer (``stored_blocks``' slab) have a voxel other
    than the background in their stored window. The slab is reduced along x first (a
    column is all background where its largest and smallest values both are), then each
    window's 8 columns and its apron column and row on the (y, z) plane: two passes over
    the slab and none over its windows (their 1.4x overlap)."""
    background = np.float32(background)
    columns = (slab.max(axis=0) != background) | (slab.min(axis=0) != background)  # (8 by + 1, 8 bz + 1)
    by, bz = (columns.shape[0] - 1) // BRICK, (columns.shape[1] - 1) // BRICK
    own = columns[: BRICK * by, : BRICK * bz].reshape(by, BRICK, bz, BRICK).any(axis=(1, 3))
    next_row = columns[BRICK::BRICK, : BRICK * bz].reshape(by, bz, BRICK).any(axis=2)  # y = 8 (b + 1)
    next_column = columns[: BRICK * by, BRICK::BRICK].reshape(by, BRICK, bz).any(axis=1)  # z = 8 (c + 1)
    return own | next_row | next_column | columns[BRICK::BRICK, BRICK::BRICK]


def collect_bricks(pieces, background: float = 0.0, first_voxel=(0, 0, 0)):
    """Step generator over the pieces of a box, each (bx, by, bz, slab): the bricks of layer bx
    from brick (by, bz) on, ``slab`` shaped (STORED, BRICK ny + 1, BRICK nz + 1) for ny x nz
    of them (voxels past the box hold the background, or anything: a clamped sample never
    weighs them). Keeps the bricks with a stored voxel other than the background
    (``stored_windows``) and yields (bx + 1, bricks kept so far) after each piece; returns
    (coords, bricks). A voxel that is not finite is refused, named by its index in the file
    (the box's first voxel is ``first_voxel`` there). A piece may be a whole layer."""
    coords, bricks, kept = [], [], 0
    for bx, by, bz, slab in pieces:
        present = np.argwhere(stored_windows(slab, background))
        if len(present):
            layer = stored_blocks(slab)[present[:, 0], present[:, 1]]  # a copy: the slab is reused
            bad = first_nonfinite_index(layer)
            if bad is not None:  # never a NaN in a texture
                n, i, j, k = bad
                box = (BRICK * bx + i, BRICK * (by + int(present[n, 0])) + j, BRICK * (bz + int(present[n, 1])) + k)
                voxel = tuple(int(a) + int(b) for a, b in zip(box, first_voxel, strict=True))
                raise VolVizError(f"value {layer[bad]} at voxel {voxel} is not finite")
            coords.append(np.column_stack([np.full(len(present), bx), present + (by, bz)]).astype(np.int32))
            bricks.append(layer)
            kept += len(present)
        yield bx + 1, kept
    coords = np.concatenate(coords) if coords else np.zeros((0, 3), np.int32)
    bricks = np.concatenate(bricks) if bricks else np.zeros((0, STORED, STORED, STORED), np.float32)
    return coords, bricks


@dataclass
class SparseVolume:
    """A scalar field on a regular grid of ``shape`` voxels held as its stored bricks.

    coords : (n, 3) int32 brick indices (bx, by, bz) of the stored bricks
    bricks : (n, STORED, STORED, STORED) float32, each brick's voxels and its apron
    background : the value of every voxel outside the stored bricks
    index_to_world, field_name, units, magnification : as ``Volume``'s
    """

    shape: tuple[int, int, int]
    index_to_world: np.ndarray
    coords: np.ndarray
    bricks: np.ndarray
    background: float = 0.0
    field_name: str = "density"
    units: str = ""
    magnification: float = 1.0
    _ranges: tuple = field(default=None, repr=False, compare=False)

    # What importers and the panel ask of every volume: a VDB's stored bricks are float32,
    # never masked, one time step, a field of its own, not a label map.
    source_dtype = "float32"
    masked_voxels = 0
    time_step, time_steps = 0, 1
    channel = -1
    labels = False

    def __post_init__(self):
        self.shape = tuple(int(n) for n in self.shape)
        self.index_to_world = np.asarray(self.index_to_world, dtype=np.float64)
        self.coords = np.asarray(self.coords, dtype=np.int32).reshape(-1, 3)
        self.bricks = np.asarray(self.bricks, dtype=np.float32).reshape(-1, STORED, STORED, STORED)
        if len(self.coords) != len(self.bricks):
            raise ValueError("one brick index per stored brick")
        if len(self.coords) and (self.coords.min() < 0 or np.any(self.coords.max(axis=0) >= brick_grid(self.shape))):
            raise ValueError("a stored brick lies outside the box")

    @classmethod
    def from_pieces(cls, shape, index_to_world, pieces, background: float = 0.0, **names) -> SparseVolume:
        """The stored bricks of a box read piece by piece (``collect_bricks``)."""
        coords, bricks = run_steps(collect_bricks(pieces, background))
        return cls(shape, index_to_world, coords, bricks, float(background), **names)

    @classmethod
    def from_volume(cls, volume: Volume, background: float = 0.0) -> SparseVolume:
        """The stored bricks of a dense volume (tests; the same bricks a VDB of it gives)."""
        padded_shape = (BRICK * brick_grid(volume.shape)[0] + 1, *slab_shape(volume.shape)[1:])
        padded = np.full(padded_shape, np.float32(background), dtype=np.float32)
        nx, ny, nz = volume.shape
        padded[:nx, :ny, :nz] = volume.data
        layers = ((bx, 0, 0, padded[BRICK * bx : BRICK * bx + STORED]) for bx in range(brick_grid(volume.shape)[0]))
        return cls.from_pieces(
            volume.shape, volume.index_to_world, layers, background, field_name=volume.field_name, units=volume.units
        )

    @property
    def voxel_size(self) -> tuple[float, float, float]:
        return tuple(float(v) for v in np.linalg.norm(self.index_to_world[:3, :3], axis=0))

    @property
    def stored_bytes(self) -> int:
        """Bytes of the stored bricks (the atlas, before its unused slots)."""
        return int(self.bricks.nbytes)

    @property
    def dense_bytes(self) -> int:
        """Bytes the box would take densely at float32."""
        return 4 * math.prod(self.shape)

    @property
    def fill(self) -> float:
        """The fraction of the box's bricks that are stored."""
        return len(self.coords) / max(1, math.prod(brick_grid(self.shape)))

    def unit_box_to_world(self) -> np.ndarray:
        return unit_box_matrix(self.index_to_world, self.shape)

    def world_corners(self) -> np.ndarray:
        cube = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
        return (cube @ self.unit_box_to_world().T)[:, :3]

    def values(self) -> np.ndarray:
        """The stored bricks' own voxels inside the box (no apron), flat: the field where it
        is not background (and the background voxels that share a brick with it)."""
        inside = np.minimum(BRICK, np.asarray(self.shape) - BRICK * self.coords)  # (n, 3) voxels per axis
        ramp = np.arange(BRICK)
        mx, my, mz = (ramp[None, :] < inside[:, axis : axis + 1] for axis in range(3))
        mask = mx[:, :, None, None] & my[:, None, :, None] & mz[:, None, None, :]
        return self.bricks[:, :BRICK, :BRICK, :BRICK][mask]

    def stats(self) -> GridStats:
        """``Volume.stats`` of the box (the background counted for every voxel not stored)."""
        values = self.values()
        outside = math.prod(self.shape) - values.size
        lo, hi = (float(values.min()), float(values.max())) if values.size else (self.background, self.background)
        if outside:
            lo, hi = min(lo, self.background), max(hi, self.background)
        return GridStats(
            name=self.field_name,
            shape=self.shape,
            voxel_size=self.voxel_size,
            index_to_world=tuple(tuple(float(v) for v in row) for row in self.index_to_world),
            min=lo,
            max=hi,
            sum=float(values.sum(dtype=np.float64)) + outside * self.background,
            active_voxels=int(np.count_nonzero(values)) + (outside if self.background != 0 else 0),
        )

    def dense(self) -> np.ndarray:
        """The box as a dense array (tests and small volumes), refused past 1 GiB."""
        if self.dense_bytes > 1 << 30:
            raise VolVizError(f"a dense copy of {self.shape} voxels would take {self.dense_bytes / 2**30:.1f} GiB")
        bx, by, bz = brick_grid(self.shape)
        out = np.full((BRICK * bx, BRICK * by, BRICK * bz), np.float32(self.background), dtype=np.float32)
        for (i, j, k), brick in zip(self.coords, self.bricks, strict=True):
            out[BRICK * i : BRICK * i + BRICK, BRICK * j : BRICK * j + BRICK, BRICK * k : BRICK * k + BRICK] = brick[
                :BRICK, :BRICK, :BRICK
            ]
        nx, ny, nz = self.shape
        return out[:nx, :ny, :nz]

    def index_grid(self) -> np.ndarray:
        """(bx, by, bz) float32: each brick's slot in the atlas, ABSENT where not stored
        (float32 holds every slot exactly below 2^24)."""
        grid = np.full(brick_grid(self.shape), ABSENT, dtype=np.float32)
        if len(self.coords):
            grid[tuple(self.coords.T)] = np.arange(len(self.coords), dtype=np.float32)
        return grid

    def atlas_layout(self, max_side: int) -> tuple[int, int, int]:
        """Slots along each axis of the atlas (slot s at (s % ax, s // ax % ay, s // (ax ay))),
        about cubic, each side at most ``max_side`` texels; refused when the bricks cannot fit."""
        n = max(1, len(self.coords))
        most = max_side // STORED
        ax = min(most, math.ceil(n ** (1 / 3)))
        ay = min(most, math.ceil(math.sqrt(n / ax)))
        az = math.ceil(n / (ax * ay))
        if az > most or n >= 1 << 24:
            raise VolVizError(
                f"{n:,} stored bricks do not fit one 3D texture of {max_side} texels a side "
                f"({most**3:,} bricks at most)",
                element=self.field_name,
            )
        return ax, ay, az

    def atlas(self, max_side: int) -> np.ndarray:
        """(ax STORED, ay STORED, az STORED) float32: the stored bricks side by side, unused
        slots background."""
        ax, ay, az = self.atlas_layout(max_side)
        slots = np.full((az * ay * ax, STORED, STORED, STORED), np.float32(self.background), dtype=np.float32)
        slots[: len(self.bricks)] = self.bricks
        # slot s = sx + ax (sy + ay sz): as (az, ay, ax, i, j, k), then the bricks' axes beside their slots'.
        blocks = slots.reshape(az, ay, ax, STORED, STORED, STORED).transpose(2, 3, 1, 4, 0, 5)
        return np.ascontiguousarray(blocks).reshape(ax * STORED, ay * STORED, az * STORED)

    def value_ranges(self) -> tuple[np.ndarray, np.ndarray]:
        """(mins, maxs) per brick of ``core.empty_space``'s grid (the same bricks): the values
        a sample in that brick can read, which ``empty_space.brick_value_ranges`` takes over
        the brick and a one-voxel apron either side. Bound here by the stored bricks b - 1
        and b along each axis (voxels BRICK (b - 1) .. BRICK b + BRICK), background for
        absent ones."""
        if self._ranges is None:
            mins = np.full(brick_grid(self.shape), np.float32(self.background), dtype=np.float32)
            maxs = mins.copy()
            if len(self.coords):
                index = tuple(self.coords.T)
                mins[index] = self.bricks.min(axis=(1, 2, 3))
                maxs[index] = self.bricks.max(axis=(1, 2, 3))
            for axis in range(3):
                lo = [slice(None)] * 3
                hi = [slice(None)] * 3
                lo[axis], hi[axis] = slice(1, None), slice(None, -1)
                np.minimum(mins[tuple(lo)], mins[tuple(hi)].copy(), out=mins[tuple(lo)])
                np.maximum(maxs[tuple(lo)], maxs[tuple(hi)].copy(), out=maxs[tuple(lo)])
            self._ranges = (mins, maxs)
        return self._ranges
