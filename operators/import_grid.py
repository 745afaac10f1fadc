"""Import a grid file: read it, write it as OpenVDB, make Volume objects.

``import_grid`` is the Python API (the operators, the command line and the
tests call it); the operator classes below only read their properties.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import bpy
import numpy as np
from bpy_extras.io_utils import ImportHelper

from ..core.errors import VolVizError
from ..core.readers import FORMATS, read_grid
from ..core.transfer_function import PRESET_LABELS, PRESET_RANGES, TransferFunction, default_extinction
from ..core.transfer_function import preset as preset_tf
from ..core.value_statistics import value_statistics
from ..core.volume import Volume
from ..addon.vdb_files import read_vdb, vdb_output_path, write_vdb
from ..addon.volume_object import create_volume_object, remove_objects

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


def default_transfer_function(volume: Volume, preset: str = "grey_ramp", statistics=None) -> TransferFunction:
    """The preset over the data's robust range (or the preset's own range), dense
    enough to show structure across the volume. ``statistics``: the volume's
    ``value_statistics`` when the caller has them already."""
    extent = float(np.ptp(volume.world_corners(), axis=0).max())
    value_range = PRESET_RANGES.get(preset) or (statistics or value_statistics(volume)).robust_range()
    return preset_tf(preset, value_range, default_extinction(extent))


def object_with_default_tf(collection, vdb_path, volume: Volume, name: str, *, preset: str = "grey_ramp", source=None):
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
    preset: str = "grey_ramp",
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


# -- operators --------------------------------------------------------------------------------

PRESET_ITEMS = [(key, label, f"Start from the {label} transfer function") for key, label in PRESET_LABELS.items()]


class ImportGridBase(ImportHelper):
    """Shared properties of the per-format import operators."""

    bl_options = {"REGISTER", "UNDO", "PRESET"}
    format_name = None

    use_voxel_size: bpy.props.BoolProperty(
        name="Override Voxel Size", description="Use the voxel size below instead of the file's", default=False
    )
    voxel_size: bpy.props.FloatVectorProperty(
        name="Voxel Size",
        description="World size of one voxel along x, y, z",
        size=3,
        default=(0.01, 0.01, 0.01),
        min=1e-12,
        subtype="XYZ_LENGTH",
        unit="LENGTH",
    )
    use_origin: bpy.props.BoolProperty(
        name="Override Origin", description="Place voxel (0, 0, 0) at the origin below", default=False
    )
    origin: bpy.props.FloatVectorProperty(
        name="Origin",
        description="World position of voxel (0, 0, 0)",
        size=3,
        default=(0.0, 0.0, 0.0),
        subtype="TRANSLATION",
        unit="LENGTH",
    )
    field_name: bpy.props.StringProperty(
        name="Field", description="Only this field / array / grid (empty: all, or the file name)", default=""
    )
    nonfinite: bpy.props.EnumProperty(
        name="NaN / Inf",
        description="What to do with non-finite values",
        items=[
            ("refuse", "Refuse", "Stop with an error naming the first bad voxel"),
            ("mask", "Mask", "Set them to 0 and leave them out of the volume (reported)"),
        ],
    )
    preset: bpy.props.EnumProperty(
        name="Transfer Function", description="Initial transfer function", items=PRESET_ITEMS
    )

    def format_options(self) -> dict:
        return {}

    def execute(self, context):
        try:
            result = import_grid(
                self.filepath,
                format_name=self.format_name,
                voxel_size=tuple(self.voxel_size) if self.use_voxel_size else None,
                origin=tuple(self.origin) if self.use_origin else None,
                field_name=self.field_name or None,
                nonfinite=self.nonfinite,
                preset=self.preset,
                collection=context.collection,
                **self.format_options(),
            )
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        for other in context.selected_objects:
            other.select_set(False)
        for name in result.object_names:
            bpy.data.objects[name].select_set(True)
        context.view_layer.objects.active = bpy.data.objects[result.object_names[0]]
        masked = sum(v.masked_voxels for v in result.volumes)
        note = f"; {masked} NaN/Inf voxels masked" if masked else ""
        self.report({"INFO"}, f"Imported {len(result.volumes)} field(s) to {result.vdb_path}{note}")
        return {"FINISHED"}


def _operator_for(key: str, label: str, extensions: tuple, format_name: str | None) -> type:
    glob = ";".join(f"*{ext}" for ext in extensions)
    attrs = {
        "__doc__": f"Import {label} ({', '.join(extensions)}) as an OpenVDB-backed Volume with a transfer function",
        "bl_idname": f"volviz.import_{key}",
        "bl_label": f"Import {label} (VolViz)",
        "format_name": format_name,
        "filename_ext": extensions[0],
        "__annotations__": {"filter_glob": bpy.props.StringProperty(default=glob, options={"HIDDEN"})},
    }
    return type(f"VOLVIZ_OT_import_{key}", (ImportGridBase, bpy.types.Operator), attrs)


class VOLVIZ_OT_import_raw(ImportGridBase, bpy.types.Operator):
    """Import raw binary voxels with the dimensions, type, byte order and header size you give"""

    bl_idname = "volviz.import_raw"
    bl_label = "Import Raw Voxels (VolViz)"
    format_name = "raw"
    filename_ext = ".raw"
    filter_glob: bpy.props.StringProperty(default="*.raw;*.bin;*.dat", options={"HIDDEN"})
    shape: bpy.props.IntVectorProperty(
        name="Dimensions", description="Voxels along x, y, z", size=3, min=1, default=(64, 64, 64)
    )
    dtype: bpy.props.EnumProperty(
        name="Type",
        description="Value type of each voxel",
        items=[(t, t, f"{t} voxels") for t in ("uint8", "uint16", "int16", "int32", "float16", "float32", "float64")],
        default="uint8",
    )
    byte_order: bpy.props.EnumProperty(
        name="Byte Order",
        description="Endianness of multi-byte values",
        items=[("little", "Little Endian", ""), ("big", "Big Endian", "")],
    )
    header_bytes: bpy.props.IntProperty(name="Header Bytes", description="Bytes to skip before the voxels", min=0)

    def format_options(self) -> dict:
        return {
            "shape": tuple(self.shape),
            "dtype": self.dtype,
            "byte_order": self.byte_order,
            "header_bytes": self.header_bytes,
        }


# A generic import (format from the extension), one per registered format
# (raw has its own, with its options), and OpenVDB.
ALL_EXTENSIONS = tuple(ext for f in FORMATS.values() for ext in f.extensions) + (".vdb",)
VOLVIZ_OT_import_grid = _operator_for("grid", "Volume Grid", ALL_EXTENSIONS, None)
classes = (
    VOLVIZ_OT_import_grid,
    *(_operator_for(f.name, f.label, f.extensions, f.name) for f in FORMATS.values() if f.name != "raw"),
    _operator_for(VDB_FORMAT, "OpenVDB", (".vdb",), VDB_FORMAT),
    *((VOLVIZ_OT_import_raw,) if "raw" in FORMATS else ()),
)


def menu_import(self, context):
    for cls in classes:
        self.layout.operator(cls.bl_idname, text=cls.bl_label.removeprefix("Import "))
