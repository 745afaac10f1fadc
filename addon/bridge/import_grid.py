"""Import a grid file into Blender: read it (any reader, or OpenVDB), write it as
OpenVDB, make one Volume object per field with the default transfer function.

``import_grid`` is the Python API (the operators, the command line and the tests
call it); everything that can fail on bad input runs before any Blender data is made.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from ...core import defaults
from ...core.errors import MemoryLimit
from ...core.label_maps import label_ids, label_masks
from ...core.names import text_name
from ...core.progress import run_steps, run_with_progress
from ...core.readers import read_grid, refuse_unused_options
from ...core.sparse_volume import SparseVolume
from ...core.transfer_function import TransferFunction
from ...core.value_statistics import value_statistics
from ...core.vdb_placement import is_vdb, magnified_for_vdb
from ...core.volume import Volume
from ...core.volume_tf import default_transfer_function
from .vdb_read import read_vdb_placed
from .vdb_write import vdb_output_path, write_vdb
from .volume_object import create_volume_object, remove_objects


@dataclass(frozen=True)
class ImportResult:
    volumes: list
    tfs: list
    vdb_path: Path
    object_names: list

    @property
    def volume(self) -> Volume:
        return self.volumes[0]

    @property
    def tf(self) -> TransferFunction:
        return self.tfs[0]

    @property
    def object_name(self) -> str | None:
        return self.object_names[0] if self.object_names else None


def object_with_default_tf(
    collection,
    vdb_path,
    volume: Volume,
    name: str,
    *,
    preset: str = defaults.PRESET,
    source=None,
    style: str = defaults.STYLE,
    log_scale: bool = False,
):
    """A Volume object for one grid of ``vdb_path`` with the preset's default TF (over log10
    of the values with ``log_scale``), the value statistics computed once for both the TF's
    range and the panel, in ``style`` (default: the emission-absorption the preview shows, as
    every import starts)."""
    statistics = value_statistics(volume)
    return create_volume_object(
        collection,
        vdb_path,
        volume.field_name,
        default_transfer_function(volume, preset, statistics, log_scale),
        name,
        preset=preset,
        style=style,
        statistics=statistics,
        source=source,
        units=volume.units,
        magnification=volume.magnification,
    )


def read_volumes(
    path,
    *,
    format_name=None,
    voxel_size=None,
    origin=None,
    field_name=None,
    nonfinite="refuse",
    scale=None,
    sparse: bool = False,
    progress: bool = False,
    **format_options,
) -> list:
    """Volumes of any supported file, .vdb included (read through Blender's openvdb), placed
    in metres: ``scale`` metres per file length unit (default: the unit the file states;
    an OpenVDB file's placement is taken as metres). Voxels too small for OpenVDB (under
    0.1 mm: micrometres, angstroms) are magnified by a power of ten (``magnified_for_vdb``;
    ``world_scale`` says by how much). ``sparse``: a VDB's grids as the preview draws them
    (``read_vdb_drawable``: a cloud too big for its dense box as its stored bricks, with a
    progress bar when ``progress``), for callers that need no dense array (info, a VDB
    linked where it is)."""
    path = Path(path)
    if is_vdb(path, format_name):
        refuse_unused_options("OpenVDB", list(format_options), path)
        return read_vdb_placed(
            path, field_name, voxel_size=voxel_size, origin=origin, scale=scale, sparse=sparse, progress=progress
        )
    options = {"format_name": format_name, "voxel_size": voxel_size, "origin": origin, "field_name": field_name,
               "nonfinite": nonfinite, "scale": scale, **format_options}  # fmt: skip
    try:
        volumes = read_grid(path, **options)
    except MemoryLimit as refusal:
        # Past memory as a dense array: a mappable file is read as its stored bricks.
        return [read_past_memory(path, refusal, progress=progress, **options)]
    return [magnified_for_vdb(v) for v in volumes]  # what the VDB (and so Blender) can hold


def read_past_memory(path: Path, refusal: MemoryLimit, *, format_name, voxel_size, origin, field_name, nonfinite,
                     scale, progress: bool = False, **format_options) -> SparseVolume:  # fmt: skip
    """A grid file too big for a dense array, as its stored bricks (``core.readers.sparse_grids``):
    a memory-mapped .npy, raw or raw-encoded NRRD, kept within half the memory available
    (the bricks and OpenVDB's copy of them). Any other file is refused as the dense read was."""
    from ...core.memory_budget import available_memory_bytes
    from ...core.readers import format_for
    from ...core.readers.placement import Placement
    from ...core.readers.sparse_grids import MAPPERS, sparse_steps

    fmt = format_for(path, format_name)
    if fmt.name not in MAPPERS:
        raise refusal
    if nonfinite != "refuse":
        raise MemoryLimit(f"{refusal.reason}; read as bricks, a grid past memory takes no --nonfinite mask",
                          path=refusal.path, element=refusal.element)  # fmt: skip
    mapped = MAPPERS[fmt.name](path, Placement(voxel_size=voxel_size, origin=origin, scale=scale), field_name,
                                **format_options)  # fmt: skip
    steps = sparse_steps(mapped, available_memory_bytes() // 4)  # the bricks, and OpenVDB's copy of them
    return run_with_progress(steps, f"{path.name}: bricks", show=progress)


def _object_name(path: Path, volume: Volume, count: int) -> str:
    stem = text_name(path.name.split(".")[0] or path.stem)
    return stem if count == 1 and volume.field_name in (stem, text_name(path.stem)) else f"{stem} {volume.field_name}"


@dataclass(frozen=True)
class GridRead:
    """What ``grid_import_steps`` hands to ``make_grid_objects``: the file's volumes, their
    TFs and statistics, and the VDB the objects read."""

    path: Path
    volumes: list
    tfs: list
    statistics: list
    vdb_path: Path
    preset: str


def grid_import_steps(
    path,
    vdb_path=None,
    *,
    format_name=None,
    voxel_size=None,
    origin=None,
    field_name=None,
    nonfinite: str = "refuse",
    scale: float | None = None,
    preset: str = defaults.PRESET,
    tf: TransferFunction | None = None,
    labels: bool | None = None,
    **format_options,
):
    """Read, classify and write a grid file as (stage, done, total) steps; returns a
    GridRead. Nothing is made in Blender. An OpenVDB file placed as it is (no voxel size
    or origin given) is not copied unless ``vdb_path`` names another file: the objects
    read it where it is.

    labels : read every field as a label map (True), none (False), or as the file says
    (None: a NIfTI label intent); a label map's VDB also holds one mask grid per label
    (``core.label_maps.label_masks``) for Cycles and EEVEE."""
    path = Path(path)
    yield "read", 0, 3
    in_place = is_vdb(path, format_name) and voxel_size is None and origin is None and field_name is None
    linked = in_place and (vdb_path is None or _same(vdb_path, path))
    volumes = read_volumes(
        path,
        format_name=format_name,
        voxel_size=voxel_size,
        origin=origin,
        field_name=field_name,
        nonfinite=nonfinite,
        scale=scale,
        sparse=linked and labels is None,  # a VDB linked where it is: a cloud too big for a dense box as bricks
        **format_options,
    )
    if labels is not None:
        volumes = [dataclasses.replace(v, labels=bool(labels)) for v in volumes]
    for v in volumes:
        if v.labels:
            label_ids(v.data, path=path, element=v.field_name)  # integer IDs, or an error naming the file
    yield "classify", 1, 3
    statistics = [value_statistics(v) for v in volumes]
    tfs = [tf or default_transfer_function(v, preset, st) for v, st in zip(volumes, statistics, strict=True)]
    yield "write", 2, 3
    if linked:
        vdb_path = path
    else:
        vdb_path = vdb_output_path(path, vdb_path)
        write_vdb(vdb_path, [*volumes, *(mask for v in volumes if v.labels for mask in label_masks(v))])
    return GridRead(path, volumes, tfs, statistics, Path(vdb_path), "custom" if tf is not None else preset)


def _same(a, b) -> bool:
    return Path(a).resolve() == Path(b).resolve()


def make_grid_objects(read: GridRead, collection, style: str = defaults.STYLE) -> list:
    """One Volume object per field of ``read``, all or none; their names."""
    made = []
    try:
        for volume, volume_tf, volume_statistics in zip(read.volumes, read.tfs, read.statistics, strict=True):
            obj = create_volume_object(
                collection,
                read.vdb_path,
                volume.field_name,
                volume_tf,
                _object_name(read.path, volume, len(read.volumes)),
                preset=read.preset,
                style=style,
                statistics=volume_statistics,
                source=read.path,
                label_ids=label_ids(volume.data) if volume.labels else None,
                units=volume.units,
                magnification=volume.magnification,
            )
            obj.volviz.additive = volume.channel >= 0  # microscopy channels add up in the preview
            made.append(obj)
    except BaseException:
        remove_objects(made)
        raise
    return [obj.name for obj in made]


def import_grid(
    path,
    vdb_path=None,
    *,
    style: str = defaults.STYLE,
    collection=None,
    **options,
) -> ImportResult:
    """Read ``path``, write every field into ``vdb_path`` (default: beside the input; an
    OpenVDB file is read where it is) and, when a collection is given, link one Volume
    object per field.

    options : ``grid_import_steps``' (format, placement, field, NaN policy, preset, tf:
    the transfer function for every field, default the preset over each field's robust
    range). Everything that can fail on bad input (reading, validation, writing) runs
    before any Blender datablock is made; a failure while making them removes what was made.
    """
    read = run_steps(grid_import_steps(path, vdb_path, **options))
    names = make_grid_objects(read, collection, style) if collection is not None else []
    return ImportResult(read.volumes, read.tfs, read.vdb_path, names)
