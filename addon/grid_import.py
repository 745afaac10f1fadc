"""Import a grid file into Blender: read it (any reader, or OpenVDB), write it as
OpenVDB, make one Volume object per field with the default transfer function.

``import_grid`` is the Python API (the operators, the command line and the tests
call it); everything that can fail on bad input runs before any Blender data is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import defaults
from ..core.readers import read_grid
from ..core.transfer_function import PRESET_RANGES, TransferFunction, default_extinction
from ..core.transfer_function import preset as preset_tf
from ..core.value_statistics import value_statistics
from ..core.volume import Volume
from .vdb_files import read_vdb, vdb_output_path, write_vdb
from .volume_object import create_volume_object, remove_objects

VDB_FORMAT = "vdb"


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


def default_transfer_function(volume: Volume, preset: str = defaults.PRESET, statistics=None) -> TransferFunction:
    """The preset over the data's robust range (or the preset's own range), dense
    enough to show structure across the volume. ``statistics``: the volume's
    ``value_statistics`` when the caller has them already."""
    extent = float(np.ptp(volume.world_corners(), axis=0).max())
    value_range = PRESET_RANGES.get(preset) or (statistics or value_statistics(volume)).robust_range()
    return preset_tf(preset, value_range, default_extinction(extent))


def object_with_default_tf(
    collection, vdb_path, volume: Volume, name: str, *, preset: str = defaults.PRESET, source=None
):
    """A Volume object for one grid of ``vdb_path`` with the preset's default TF, the value
    statistics computed once for both the TF's range and the panel."""
    statistics = value_statistics(volume)
    return create_volume_object(
        collection,
        vdb_path,
        volume.field_name,
        default_transfer_function(volume, preset, statistics),
        name,
        preset=preset,
        statistics=statistics,
        source=source,
    )


def read_volumes(
    path, *, format_name=None, voxel_size=None, origin=None, field_name=None, nonfinite="refuse", **format_options
) -> list:
    """Volumes of any supported file, .vdb included (read through Blender's openvdb)."""
    path = Path(path)
    if format_name == VDB_FORMAT or (format_name is None and path.suffix.lower() == ".vdb"):
        return read_vdb(path, field_name)
    return read_grid(
        path,
        format_name=format_name,
        voxel_size=voxel_size,
        origin=origin,
        field_name=field_name,
        nonfinite=nonfinite,
        **format_options,
    )


def _object_name(path: Path, volume: Volume, count: int) -> str:
    stem = path.name.split(".")[0] or path.stem
    return stem if count == 1 and volume.field_name in (stem, path.stem) else f"{stem} {volume.field_name}"


def import_grid(
    path,
    vdb_path=None,
    *,
    format_name=None,
    voxel_size=None,
    origin=None,
    field_name=None,
    nonfinite: str = "refuse",
    preset: str = defaults.PRESET,
    tf: TransferFunction | None = None,
    style: str = "scattering",
    collection=None,
    **format_options,
) -> ImportResult:
    """Read ``path``, write every field into ``vdb_path`` (default: beside the
    input) and, when a collection is given, link one Volume object per field.

    tf : the transfer function for every field (default: ``preset`` over each field's robust range).
    Everything that can fail on bad input (reading, validation, writing) runs
    before any Blender datablock is made; a failure while making them removes
    what was made.
    """
    path = Path(path)
    volumes = read_volumes(
        path,
        format_name=format_name,
        voxel_size=voxel_size,
        origin=origin,
        field_name=field_name,
        nonfinite=nonfinite,
        **format_options,
    )
    statistics = [value_statistics(v) for v in volumes]
    tfs = [tf or default_transfer_function(v, preset, st) for v, st in zip(volumes, statistics, strict=True)]
    vdb_path = vdb_output_path(path, vdb_path)
    write_vdb(vdb_path, volumes)
    names = []
    if collection is not None:
        made = []
        try:
            for volume, volume_tf, volume_statistics in zip(volumes, tfs, statistics, strict=True):
                obj = create_volume_object(
                    collection,
                    vdb_path,
                    volume.field_name,
                    volume_tf,
                    _object_name(path, volume, len(volumes)),
                    preset="custom" if tf is not None else preset,
                    style=style,
                    statistics=volume_statistics,
                    source=path,
                )
                made.append(obj)
        except BaseException:
            remove_objects(made)
            raise
        names = [obj.name for obj in made]
    return ImportResult(volumes, tfs, vdb_path, names)
