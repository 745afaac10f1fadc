"""Import a grid file: read it, write it as OpenVDB, make Volume objects.

``import_grid`` is the Python API (the operators, the command line and the
tests call it); the operator classes below only read their properties.
"""

from __future__ import annotations

import bpy

from ..addon.grid_import import VDB_FORMAT, grid_import_steps, is_vdb, make_grid_objects
from ..addon.import_dialog import ImportDialog
from ..addon.stepped_operator import SteppedOperator
from ..core.file_kinds import GRID_EXTENSIONS
from ..core.readers import FORMATS
from ..core.transfer_function import PRESET_LABELS

# -- operators --------------------------------------------------------------------------------

PRESET_ITEMS = [(key, label, f"Start from the {label} transfer function") for key, label in PRESET_LABELS.items()]


class ImportGridBase(SteppedOperator, ImportDialog):
    """Shared properties of the per-format import operators."""

    bl_options = {"REGISTER", "UNDO", "PRESET"}
    format_name = None
    cancel_message = "Grid import cancelled; nothing made"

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
    use_scale: bpy.props.BoolProperty(
        name="Override Scale",
        description="Place the file's lengths at the metres per unit below, instead of converting the unit the "
        "file states (millimetres: 0.001 m; a file that states none is taken as metres)",
        default=False,
    )
    scale: bpy.props.FloatProperty(
        name="Metres per Unit", description="World metres per length unit of the file", min=1e-12, default=0.001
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
    time_step: bpy.props.IntProperty(
        name="Time Step",
        description="Of a 4D file (NIfTI, MGH, PAR/REC, a TIFF hyperstack): the step to import, from 0 "
        "(the import says how many the file holds)",
        min=0,
        default=0,
    )

    def format_options(self) -> dict:
        return {"time_step": self.time_step} if self.time_step else {}

    def _start(self):
        self._steps = grid_import_steps(
            self.filepath,
            None if self._in_place() else self.vdb_output(),
            format_name=self.format_name,
            voxel_size=tuple(self.voxel_size) if self.use_voxel_size else None,
            origin=tuple(self.origin) if self.use_origin else None,
            field_name=self.field_name or None,
            nonfinite=self.nonfinite,
            scale=self.scale if self.use_scale else None,
            preset=self.preset,
            **self.format_options(),
        )

    def _in_place(self) -> bool:
        """An OpenVDB file is read where it is (no copy), unless an output is given."""
        return is_vdb(self.filepath, self.format_name) and not self.output

    def _finish(self, context, read):
        names = make_grid_objects(read, context.collection)
        for other in context.selected_objects:
            other.select_set(False)
        for name in names:
            bpy.data.objects[name].select_set(True)
        context.view_layer.objects.active = bpy.data.objects[names[0]]
        self.make_render_ready(context)
        masked = sum(v.masked_voxels for v in read.volumes)
        note = f"; {masked} NaN/Inf voxels masked" if masked else ""
        steps = max(v.time_steps for v in read.volumes)
        if steps > 1:
            note += f"; time step {read.volumes[0].time_step} of {steps} (0..{steps - 1}: Time Step imports another)"
        self.report({"INFO"}, f"Imported {len(read.volumes)} field(s) to {read.vdb_path}{note}")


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
VOLVIZ_OT_import_grid = _operator_for("grid", "Volume Grid", GRID_EXTENSIONS, None)
classes = (
    VOLVIZ_OT_import_grid,
    *(_operator_for(f.name, f.label, f.extensions, f.name) for f in FORMATS.values() if f.name != "raw"),
    _operator_for(VDB_FORMAT, "OpenVDB", (".vdb",), VDB_FORMAT),
    *((VOLVIZ_OT_import_raw,) if "raw" in FORMATS else ()),
)


def menu_import(self, context):
    for cls in classes:
        self.layout.operator(cls.bl_idname, text=cls.bl_label.removeprefix("Import ").removesuffix(" (VolViz)"))
