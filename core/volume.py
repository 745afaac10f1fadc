"""The Volume type: a dense scalar grid with its index-to-world transform.

Conventions (shared by every stage, see ../shared/design.md):

* ``data[i, j, k]`` is indexed x, y, z (the order ``openvdb.copyFromArray``
  takes) and holds the sample at grid vertex (i, j, k).
* ``index_to_world`` is a 4x4 affine in column-vector convention:
  ``world = index_to_world @ (i, j, k, 1)``.
* Voxel (i, j, k) is the cell ``[i - 1/2, i + 1/2] x ...`` around its sample,
  so the volume covers index space ``[-1/2, n - 1/2]`` on each axis. GPU
  textures, Cycles (through OpenVDB) and Mitsuba's ``gridvolume`` all place
  texel centres there; ``unit_box_to_world`` maps the texture cube
  ``[0, 1]^3`` onto that box.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError
from .names import text_name


def affine_from_voxel_size(voxel_size, origin=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Axis-aligned index-to-world affine.

    voxel_size : float or (3,) floats, world units per voxel along x, y, z
    origin : (3,) world position of voxel (0, 0, 0)'s sample
    """
    size = np.broadcast_to(np.asarray(voxel_size, dtype=np.float64), (3,))
    if not np.all(np.isfinite(size)) or np.any(size <= 0):
        raise VolVizError(f"voxel size must be finite and > 0, got {size.tolist()}", element="voxel size")
    affine = np.diag([*size, 1.0])
    affine[:3, 3] = np.asarray(origin, dtype=np.float64)
    return affine


def first_nonfinite_index(data: np.ndarray):
    """Index tuple of the first NaN/Inf in ``data``, or None when all are finite."""
    if data.size == 0 or (np.isfinite(data.min()) and np.isfinite(data.max())):
        return None  # min and max propagate NaN and show +-Inf: two passes, no mask to allocate
    bad = ~np.isfinite(data)
    return tuple(int(v) for v in np.argwhere(bad)[0])


# The grid that says where a field is defined (1 inside an FE mesh, 0 in its holes and
# outside), written beside fields whose ``active`` mask has holes (``zeros_inside``): one
# SHARED_INSIDE grid for the fields of one mesh (their masks are the same), else one per
# field named ``inside_grid_name(field)``.
INSIDE_SUFFIX = "__inside"
SHARED_INSIDE = "volviz" + INSIDE_SUFFIX


def inside_grid_name(field_name: str) -> str:
    return f"{field_name}{INSIDE_SUFFIX}"


def is_auxiliary_grid(name: str) -> bool:
    """Whether a VDB grid is a helper beside the fields (an inside mask, a label map's
    masks), not a field of its own."""
    return name.endswith(INSIDE_SUFFIX) or "__label_" in name


def unit_box_matrix(index_to_world: np.ndarray, shape) -> np.ndarray:
    """4x4 taking the box fractions [0, 1]^3 of a grid of ``shape`` voxels (voxel i spans
    i - 1/2 .. i + 1/2 in index space) to world: ``Volume.unit_box_to_world`` without the data."""
    n = np.asarray(shape, dtype=np.float64)
    tex_to_index = np.diag([*n, 1.0])
    tex_to_index[:3, 3] = -0.5
    return np.asarray(index_to_world, dtype=np.float64) @ tex_to_index


@dataclass(frozen=True)
class GridStats:
    """Summary of one grid, as printed by ``volviz info`` and ``--json``."""

    name: str
    shape: tuple[int, int, int]
    voxel_size: tuple[float, float, float]
    index_to_world: tuple[tuple[float, ...], ...]
    min: float
    max: float
    sum: float
    active_voxels: int
    length_unit: str = ""
    world_scale: float = 1.0
    time_step: int = 0
    time_steps: int = 1
    placement_note: str = ""
    world_unit: str = ""
    magnification: float = 1.0

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "shape": list(self.shape),
            "voxel_size": list(self.voxel_size),
            "index_to_world": [list(row) for row in self.index_to_world],
            "min": self.min,
            "max": self.max,
            "sum": self.sum,
            "active_voxels": self.active_voxels,
            "file_length_unit": self.length_unit,
            "world_scale": self.world_scale,
            "time_step": self.time_step,
            "time_steps": self.time_steps,
            "placement_note": self.placement_note,
            "world_unit": self.world_unit,
            "magnification": self.magnification,
        }


@dataclass(frozen=True)
class Volume:
    """A dense scalar field on a regular grid.

    data : (nx, ny, nz) float32, indexed [i, j, k] = x, y, z, finite
    index_to_world : (4, 4) float64 affine, column-vector convention
    field_name : the quantity held ("density", "temperature", ...)
    units : its unit, free text ("" when unknown)
    active : optional (nx, ny, nz) bool, False where the input had no valid value
    source_dtype : the value type in the file the data came from (data itself is float32)
    zeros_inside : voxels of value 0 that ``active`` marks stay active in OpenVDB files
    vector : the (nx, ny, nz, 3) float32 vector field whose magnitude ``data`` is (a file's
        vector array, its components in world axes as stored), named ``vector_name``; OpenVDB
        files hold it as a Vec3s grid beside ``data``'s (None for a scalar field;
        ``vector_fields.carried_vector`` makes it a ``VectorVolume``)
    """

    data: np.ndarray
    index_to_world: np.ndarray
    field_name: str = "density"
    units: str = ""
    active: np.ndarray | None = field(default=None, compare=False)
    source_dtype: str = field(default="float32", compare=False)
    # The OpenVDB file keeps active the voxels of value 0 that ``active`` marks (an FE cell
    # whose field is 0 is inside the mesh); off for readers' masks, where 0 is background.
    zeros_inside: bool = field(default=False, compare=False)
    # The length unit the file stated for its placement ("" when it states none) and the
    # metres per that unit applied (1 when the numbers were taken as metres).
    length_unit: str = field(default="", compare=False)
    world_scale: float = field(default=1.0, compare=False)
    # How the length unit was chosen where the file states none, in words ("no unit stated:
    # taken as mm, as NIfTI readers do"); "" where the file states it (or states none, as metres).
    placement_note: str = field(default="", compare=False)
    # The length unit of the world coordinates where they are not metres: particles keep their
    # file's numbers (a snapshot's Mpc as metres would not fit Blender), so one Blender unit is
    # one ``length_unit`` and ``world_scale`` the metres in it (not applied). "" for metres.
    world_unit: str = field(default="", compare=False)
    # How many times larger than the file says the volume is placed (a power of ten: voxels
    # too small for OpenVDB are magnified, addon/vdb_write.magnified_for_vdb); world_scale
    # includes it. A scale bar divides it out, so it shows the file's true lengths.
    magnification: float = field(default=1.0, compare=False)
    # Of a 4D file (time or volumes along a fourth axis): the step this volume is and how many
    # the file holds (1 for a 3D file).
    time_step: int = field(default=0, compare=False)
    time_steps: int = field(default=1, compare=False)
    # A label map (segmentation): integer IDs, sampled nearest and coloured per label.
    labels: bool = field(default=False, compare=False)
    # Channel c of a multi-channel file (microscopy), -1 for a field of its own.
    channel: int = field(default=-1, compare=False)
    # The display colour the file gives the channel (linear RGB in 0..1: OME's Channel Color,
    # an ImageJ LUT's brightest entry), None where it gives none.
    channel_color: tuple | None = field(default=None, compare=False)
    vector: np.ndarray | None = field(default=None, compare=False, repr=False)
    vector_name: str = field(default="", compare=False)

    def __post_init__(self):
        object.__setattr__(self, "field_name", text_name(str(self.field_name)))
        data = np.asarray(self.data)
        if data.ndim != 3 or min(data.shape) < 1:
            raise VolVizError(
                f"a volume needs a 3D array with every axis >= 1, got shape {data.shape}", element=self.field_name
            )
        data = np.ascontiguousarray(data, dtype=np.float32)
        bad = first_nonfinite_index(data)
        if bad is not None:
            raise VolVizError(f"value {data[bad]} at voxel {bad} is not finite", element=self.field_name)
        affine = np.asarray(self.index_to_world, dtype=np.float64)
        if affine.shape != (4, 4) or not np.all(np.isfinite(affine)):
            raise VolVizError("index_to_world must be a finite 4x4 matrix", element=self.field_name)
        if not np.allclose(affine[3], (0, 0, 0, 1)) or abs(np.linalg.det(affine[:3, :3])) < 1e-300:
            raise VolVizError("index_to_world must be an invertible affine (last row 0 0 0 1)", element=self.field_name)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "index_to_world", affine)
        if self.vector is not None:
            vector = np.ascontiguousarray(self.vector, dtype=np.float32)
            if vector.shape != (*data.shape, 3):
                raise VolVizError(f"its vector is {vector.shape}, not {(*data.shape, 3)}", element=self.field_name)
            object.__setattr__(self, "vector", vector)
            object.__setattr__(self, "vector_name", text_name(self.vector_name or self.field_name))

    def __repr__(self) -> str:
        lo, hi = float(self.data.min()), float(self.data.max())
        voxel = ", ".join(f"{v:.4g}" for v in self.voxel_size)
        unit = self.world_unit or "m"
        kind = " labels" if self.labels else ""
        steps = f", time step {self.time_step} of {self.time_steps}" if self.time_steps > 1 else ""
        units = f" {self.units}" if self.units else ""
        return (
            f"<Volume {self.field_name!r}{kind} {self.shape}, voxel ({voxel}) {unit}, "
            f"values [{lo:.4g}, {hi:.4g}]{units}{steps}>"
        )

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(n) for n in self.data.shape)

    @property
    def voxel_size(self) -> tuple[float, float, float]:
        """World length of one voxel step along i, j and k."""
        return tuple(float(v) for v in np.linalg.norm(self.index_to_world[:3, :3], axis=0))

    @property
    def has_holes(self) -> bool:
        """Whether the field is defined on part of its box only (an FE mesh's inside, with its
        holes): ``active`` marks where, and the preview interpolates among those voxels."""
        return self.zeros_inside and self.active is not None and not bool(self.active.all())

    @property
    def masked_voxels(self) -> int:
        """Voxels whose input value was NaN/Inf and were masked to 0 (see readers.arrays.to_volume)."""
        return 0 if self.active is None else int(self.active.size - np.count_nonzero(self.active))

    def same_grid(self, other: Volume) -> bool:
        """Whether ``other`` has this volume's voxels (shape and index-to-world)."""
        return self.shape == other.shape and np.allclose(self.index_to_world, other.index_to_world)

    def blended(self, other: Volume, w: float) -> np.ndarray:
        """(1 - w) this + w other on the same grid, in float64, stored as float32: a frame
        between two time steps (the baked in-between files, and the preview's blend)."""
        return ((1.0 - w) * self.data.astype(np.float64) + w * other.data).astype(np.float32)

    def unit_box_to_world(self) -> np.ndarray:
        """4x4 taking texture coordinates [0, 1]^3 to world (texel centres at (i + 1/2) / n)."""
        return unit_box_matrix(self.index_to_world, self.shape)

    def world_corners(self) -> np.ndarray:
        """(8, 3) world positions of the corners of the volume's box."""
        cube = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
        return (cube @ self.unit_box_to_world().T)[:, :3]

    def index_to_world_points(self, ijk) -> np.ndarray:
        """(N, 3) world positions of (N, 3) (possibly fractional) index coordinates."""
        ijk = np.atleast_2d(np.asarray(ijk, dtype=np.float64))
        return ijk @ self.index_to_world[:3, :3].T + self.index_to_world[:3, 3]

    def stats(self) -> GridStats:
        data = self.data
        # Active = what the OpenVDB file holds: non-zero voxels (masked ones are 0).
        active = int(np.count_nonzero(data))
        return GridStats(
            name=self.field_name,
            shape=self.shape,
            voxel_size=self.voxel_size,
            index_to_world=tuple(tuple(float(v) for v in row) for row in self.index_to_world),
            min=float(data.min()),
            max=float(data.max()),
            sum=float(data.sum(dtype=np.float64)),
            active_voxels=active,
            length_unit=self.length_unit,
            world_scale=self.world_scale,
            time_step=self.time_step,
            time_steps=self.time_steps,
            placement_note=self.placement_note,
            world_unit=self.world_unit,
            magnification=self.magnification,
        )
