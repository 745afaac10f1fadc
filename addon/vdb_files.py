"""OpenVDB files through the ``openvdb`` module bundled inside Blender."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from ..core.errors import VolVizError
from ..core.readers.common import check_allocation
from ..core.volume import Volume, unit_box_matrix


def openvdb_module():
    """Blender's own openvdb (importable only after expose_bundled_modules)."""
    import bpy

    bpy.utils.expose_bundled_modules()
    import openvdb

    return openvdb


# OpenVDB refuses an affine transform whose voxels are much under this (measured on the
# bundled openvdb: 1e-4 m voxels are accepted, 1e-5 m ones "nearly singular").
VDB_MIN_VOXEL = 1e-4


def magnified_for_vdb(volume: Volume) -> Volume:
    """``volume`` placed so that OpenVDB can hold it: voxels under VDB_MIN_VOXEL (a
    microscope's micrometres, a cryo-EM map's angstroms) are magnified by the power of ten
    that brings them to it, and ``world_scale`` (metres per file unit) says so; others as
    they are."""
    smallest = min(volume.voxel_size)
    if smallest >= VDB_MIN_VOXEL:
        return volume
    factor = 10.0 ** math.ceil(math.log10(VDB_MIN_VOXEL / smallest))
    magnified = np.diag([factor, factor, factor, 1.0]) @ volume.index_to_world
    return dataclasses.replace(volume, index_to_world=magnified, world_scale=volume.world_scale * factor)


def write_vdb(path, volumes: list[Volume]) -> Path:
    """Write volumes as float grids, one per field, atomically (temp file + rename).

    Each grid's transform is the volume's index-to-world affine, so the file
    places itself in world space; voxels equal to 0 are inactive (background),
    except those the volume's ``active`` mask marks as inside (``zeros_inside``).
    """
    vdb = openvdb_module()
    path = Path(path)
    grids = []
    for volume in volumes:
        grid = vdb.FloatGrid()
        grid.name = volume.field_name
        # copyFromArray ignores memory order and refuses read-only arrays
        # (memory-mapped inputs): hand it a C-ordered, writable float32 copy.
        grid.copyFromArray(np.array(volume.data, dtype=np.float32, order="C", copy=True))
        if volume.zeros_inside and volume.active is not None:
            # copyFromArray leaves every 0 inactive; where the volume says "inside" (an FE
            # cell with a field value of exactly 0, say) switch it on again.
            accessor = grid.getAccessor()
            for ijk in np.argwhere(volume.active & (volume.data == 0)):
                accessor.setActiveState(tuple(int(v) for v in ijk), True)
        # openvdb takes the matrix in row-vector convention (translation in the last row).
        try:
            grid.transform = vdb.createLinearTransform(volume.index_to_world.T.tolist())
        except ArithmeticError as err:  # OpenVDB's own refusal of the affine
            raise VolVizError(
                f"OpenVDB cannot hold voxels of {min(volume.voxel_size):.3g} m ({err}); give a larger scale",
                path=path,
                element=volume.field_name,
            ) from None
        if volume.units:
            grid["units"] = volume.units
        grids.append(grid)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        vdb.write(str(tmp), grids=grids)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def vdb_output_path(source, vdb_path=None) -> Path:
    """Where an import writes its VDB: ``vdb_path``, or beside the source with its stem;
    never the source itself."""
    source = Path(source)
    out = Path(vdb_path) if vdb_path else source.parent / (source.name.split(".")[0] + ".vdb")
    if out.resolve() == source.resolve():
        raise VolVizError("output would overwrite the input (give another output path)", path=source)
    return out


def _affine_of(grid) -> np.ndarray:
    transform = grid.transform
    origin = np.asarray(transform.indexToWorld((0, 0, 0)), dtype=np.float64)
    affine = np.eye(4)
    for axis in range(3):
        unit = [0, 0, 0]
        unit[axis] = 1
        affine[:3, axis] = np.asarray(transform.indexToWorld(tuple(unit))) - origin
    affine[:3, 3] = origin
    return affine


def read_vdb(path, grid_name: str | None = None) -> list[Volume]:
    """Float grids of a .vdb file as dense Volumes over their active bounding box."""
    vdb = openvdb_module()
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    try:
        grids = None
        if grid_name is not None:  # only that grid's data is read (a file may hold many fields)
            try:
                grids = [vdb.read(str(path), grid_name)]
            except KeyError:
                grids = []
        if grids is None:
            grids, _metadata = vdb.readAll(str(path))
    except Exception as err:  # openvdb raises its own IoError/ValueError types
        raise VolVizError(f"not a readable OpenVDB file ({err})", path=path) from None
    volumes = []
    for grid in grids:
        if grid_name is not None and grid.name != grid_name:
            continue
        if grid.valueTypeName not in ("float", "double"):
            continue
        lo, hi = grid.evalActiveVoxelBoundingBox()
        lo, hi = np.asarray(lo), np.asarray(hi)
        if np.any(hi < lo):  # no active voxels
            lo, hi = np.zeros(3, int), np.zeros(3, int)
        _check_dense_box(grid, tuple(int(v) for v in hi - lo + 1), path)
        array = np.zeros(tuple(int(v) for v in hi - lo + 1), dtype=np.float32)
        grid.copyToArray(array, ijk=tuple(int(v) for v in lo))
        affine = _affine_of(grid) @ _translation(lo)
        units = grid["units"] if "units" in grid else ""
        try:
            volumes.append(Volume(array, affine, field_name=grid.name or "density", units=units))
        except VolVizError as err:
            raise VolVizError(err.reason, path=path, element=f"grid {grid.name!r}") from None
    if not volumes:
        wanted = f"a float grid named {grid_name!r}" if grid_name else "a float grid"
        raise VolVizError(f"has no {wanted}", path=path)
    return volumes


def _check_dense_box(grid, shape, path) -> None:
    """Refuse, before allocating, a grid whose active voxels' bounding box does not fit in
    memory as float32: VDBs are read densely over that box, so two active voxels far apart,
    or one large active tile, would be a box of petabytes. The error gives the active count."""
    try:
        check_allocation(shape, path, f"grid {grid.name!r}")
    except VolVizError as err:
        active = int(grid.activeVoxelCount())
        raise VolVizError(
            f"{err.reason}: its {active:,} active voxels span that box, and VolViz reads a VDB densely over it",
            path=path,
            element=err.element,
        ) from None


def read_vdb_box(path, grid_name: str | None = None) -> np.ndarray:
    """The 4x4 from box fractions [0, 1]^3 to object space of a float grid's active bounding
    box: the ``unit_box_to_world`` of the Volume ``read_vdb`` gives, from the file's metadata
    alone (the bounding box OpenVDB stores with each grid; no voxel is read)."""
    vdb = openvdb_module()
    path = Path(path)
    try:
        headers = vdb.readAllGridMetadata(str(path))
        floats = [g for g in headers if g.valueTypeName in ("float", "double")]
        header = next((g for g in floats if grid_name is None or g.name == grid_name), None)
        if header is None:
            raise VolVizError(f"has no float grid named {grid_name!r}" if grid_name else "has no float grid", path=path)
        grid = vdb.readGridMetadata(str(path), header.name)
        lo, hi = np.asarray(grid["file_bbox_min"]), np.asarray(grid["file_bbox_max"])
    except VolVizError:
        raise
    except Exception as err:  # openvdb's own error types; a grid written without its bounding box
        raise VolVizError(f"cannot read the grid's bounding box ({err})", path=path) from None
    if np.any(hi < lo):
        lo = hi = np.zeros(3, int)
    return unit_box_matrix(_affine_of(grid) @ _translation(lo), hi - lo + 1)


def _translation(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m
