"""Volumes to OpenVDB files: placed so OpenVDB and Cycles hold them exactly, written
atomically as float grids with a ring of face copies, the data's box and VolViz's metadata,
and the inside masks of fields with holes; where an import writes its file."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ...core.empty_space import BRICK
from ...core.errors import VolVizError
from ...core.sparse_volume import SparseVolume
from ...core.vector_fields import carried_vector
from ...core.volume import SHARED_INSIDE, Volume, inside_grid_name
from .vdb_format import (
    CHANNEL_COLOR_METADATA,
    CHANNEL_METADATA,
    DATA_MAX_METADATA,
    DATA_MIN_METADATA,
    LENGTH_UNIT_METADATA,
    MAGNIFICATION_METADATA,
    METRES_PER_UNIT_METADATA,
    openvdb_module,
)


def write_vdb(path, volumes: list[Volume]) -> Path:
    """Write volumes as float grids, one per field, atomically (temp file + rename).

    Each grid's transform is the volume's index-to-world affine, so the file
    places itself in world space; voxels equal to 0 are inactive (background),
    except those the volume's ``active`` mask marks as inside (``zeros_inside``).
    Each grid holds its data and one ring of copies of the data's faces around it, and
    states the data's box in its metadata (``_ringed_grid``). A volume that carries a vector
    (``Volume.vector``: a file's vector array, the volume its magnitude) has it written
    beside as a Vec3s grid named ``vector_name`` (``write_vector_vdb``).
    """
    carried = [carried_vector(v) for v in volumes if getattr(v, "vector", None) is not None]
    if carried:
        return write_vector_vdb(path, carried, volumes)
    vdb = openvdb_module()
    path = Path(path)
    return _write_atomically(vdb, path, _float_grids(vdb, path, volumes))


def write_vector_vdb(path, vectors, volumes=()) -> Path:
    """Write vector fields (``core.vector_fields.VectorVolume``) as Vec3s grids, with scalar
    ``volumes`` beside them (``write_vdb``'s grids), atomically: Blender reads each vector grid
    as one (VECTOR_FLOAT, 3 channels), Houdini and OpenVDB's tools as vec3s. Each holds its data
    and one ring of copies of its faces, its data box in the metadata, as the float grids."""
    vdb = openvdb_module()
    path = Path(path)
    grids = []
    vectors = list({field.field_name: field for field in vectors}.values())  # one grid a name
    for field in vectors:
        grid = _ringed_grid(vdb, field.data, grid=vdb.Vec3SGrid())
        grid.name = field.field_name
        _place(vdb, grid, field.index_to_world, path, field.field_name, min(field.voxel_size))
        if field.units:
            grid["units"] = field.units
        grids.append(grid)
    return _write_atomically(vdb, path, grids + _float_grids(vdb, path, list(volumes)))


def _float_grids(vdb, path: Path, volumes: list[Volume]) -> list:
    """The float grids of ``volumes`` (with VolViz's metadata) and their inside masks."""
    grids = []
    for volume in volumes:
        if isinstance(volume, SparseVolume):
            grids.append(_sparse_grid(vdb, path, volume))
            continue
        inside_zeros = volume.active & (volume.data == 0) if volume.zeros_inside and volume.active is not None else None
        grid = _ringed_grid(vdb, volume.data, inside_zeros)
        grid.name = volume.field_name
        _place(vdb, grid, volume.index_to_world, path, volume.field_name, min(volume.voxel_size))
        if volume.units:
            grid["units"] = volume.units
        if volume.magnification != 1.0:
            grid[MAGNIFICATION_METADATA] = float(volume.magnification)
        if volume.channel >= 0:
            grid[CHANNEL_METADATA] = int(volume.channel)
        if volume.channel_color is not None:
            grid[CHANNEL_COLOR_METADATA] = tuple(float(c) for c in volume.channel_color)
        if volume.world_unit:
            grid[LENGTH_UNIT_METADATA] = str(volume.world_unit)
            grid[METRES_PER_UNIT_METADATA] = float(volume.world_scale)
        grids.append(grid)
    dense = [(v, g) for v, g in zip(volumes, grids, strict=True) if not isinstance(v, SparseVolume)]
    return grids + _inside_grids(vdb, [v for v, _ in dense], [g for _, g in dense])


def _sparse_grid(vdb, path: Path, volume: SparseVolume):
    """A FloatGrid of a sparse volume's stored bricks (their own voxels, inside the box; the
    background elsewhere), with its data box in the metadata. No ring of face copies: a
    cloud's faces are its background."""
    grid = vdb.FloatGrid(float(volume.background))
    inside = np.minimum(BRICK, np.asarray(volume.shape) - BRICK * volume.coords)
    for coord, brick, (nx, ny, nz) in zip(volume.coords, volume.bricks, inside, strict=True):
        grid.copyFromArray(np.ascontiguousarray(brick[:nx, :ny, :nz]), ijk=tuple(int(c) * BRICK for c in coord))
    grid.name = volume.field_name
    _place(vdb, grid, volume.index_to_world, path, volume.field_name, min(volume.voxel_size))
    if volume.units:
        grid["units"] = volume.units
    grid[DATA_MIN_METADATA] = (0, 0, 0)
    grid[DATA_MAX_METADATA] = tuple(int(n) - 1 for n in volume.shape)
    return grid


def _place(vdb, grid, index_to_world: np.ndarray, path: Path, element: str, smallest_voxel: float) -> None:
    """The grid's transform: the index-to-world affine (openvdb takes it in row-vector
    convention, the translation in the last row), refused with a message where OpenVDB
    cannot hold the voxels."""
    try:
        grid.transform = vdb.createLinearTransform(index_to_world.T.tolist())
    except ArithmeticError as err:  # OpenVDB's own refusal of the affine
        raise VolVizError(
            f"OpenVDB cannot hold voxels of {smallest_voxel:.3g} m ({err}); give a larger scale",
            path=path,
            element=element,
        ) from None


def _write_atomically(vdb, path: Path, grids: list) -> Path:
    """``grids`` written to ``path`` through a temporary file renamed over it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        vdb.write(str(tmp), grids=grids)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def _ringed_grid(vdb, data: np.ndarray, inside_zeros: np.ndarray | None = None, grid=None):
    """A FloatGrid of ``data`` ((nx, ny, nz), voxel (i, j, k) at index (i, j, k)) and one ring of
    voxels around it, each a copy of the data voxel nearest it, with the data's box in its
    metadata (DATA_MIN_METADATA, DATA_MAX_METADATA). ``grid``: an empty grid of another value
    type to fill instead (a Vec3SGrid of (nx, ny, nz, 3) ``data``: the ring around the voxels,
    not the components).

    Why the ring: a renderer of a VDB (Cycles, EEVEE, Houdini) interpolates the stored voxels
    with the background (0) beyond them, so over the outer half voxel of the box a field
    whose faces are not 0 fades towards 0, where the preview, ``volviz_ea`` and Mitsuba hold
    the face's value out to the face (texture clamp to edge). With the ring every renderer
    sees the face's value there; the material cuts at the data's box
    (``cycles_material.Clip.bounds``), as the others end there.

    inside_zeros : (nx, ny, nz) bool, voxels of value 0 to keep active (``zeros_inside``);
    copyFromArray leaves every 0 inactive (the background).
    """
    grid = vdb.FloatGrid() if grid is None else grid
    data = np.asarray(data, dtype=np.float32)
    ring = [(1, 1)] * 3 + [(0, 0)] * (data.ndim - 3)
    # copyFromArray ignores memory order and refuses read-only arrays (memory-mapped inputs):
    # np.pad hands it a new C-ordered float32 array.
    grid.copyFromArray(np.pad(data, ring, mode="edge"), ijk=(-1, -1, -1))
    if inside_zeros is not None:
        accessor = grid.getAccessor()
        for ijk in np.argwhere(np.pad(inside_zeros, 1, mode="edge")):
            accessor.setActiveState(tuple(int(v) - 1 for v in ijk), True)
    grid[DATA_MIN_METADATA] = (0, 0, 0)
    grid[DATA_MAX_METADATA] = tuple(int(n) - 1 for n in data.shape[:3])
    return grid


def _inside_grids(vdb, volumes, grids) -> list:
    """The inside masks of the fields with holes (where each is defined, for the preview to
    interpolate within it): one SHARED_INSIDE grid when their masks are the same (the
    fields of one FE mesh), else one per field."""
    holed = [(volume, grid) for volume, grid in zip(volumes, grids, strict=True) if volume.has_holes]
    if not holed:
        return []
    shared = all(v.same_grid(holed[0][0]) and np.array_equal(v.active, holed[0][0].active) for v, _ in holed)
    out = []
    for volume, grid in holed[:1] if shared else holed:
        inside = _ringed_grid(vdb, volume.active.astype(np.float32))
        inside.name = SHARED_INSIDE if shared else inside_grid_name(volume.field_name)
        inside.transform = grid.transform
        out.append(inside)
    return out


def vdb_output_path(source, vdb_path=None) -> Path:
    """Where an import writes its VDB: ``vdb_path``, or beside the source with its stem;
    never the source itself."""
    source = Path(source)
    out = Path(vdb_path) if vdb_path else source.parent / (source.name.split(".")[0] + ".vdb")
    if out.resolve() == source.resolve():
        raise VolVizError("output would overwrite the input (give another output path)", path=source)
    return out
