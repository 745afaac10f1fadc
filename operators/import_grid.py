"""Import a grid file: read it, write it as OpenVDB, make Volume objects.

``import_grid`` is the Python API (the operators, the command line and the
tests call it); the operator classes below only read their properties.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from ..addon.bridge.import_grid import grid_import_steps, make_grid_objects
from ..addon.ui.import_dialog import ImportDialog
from ..addon.ui.stepped_operator import SteppedOperator
from ..core.errors import VolVizError
from ..core.file_kinds import GRID_EXTENSIONS
from ..core.readers import FORMATS
from ..core.readers.dicom_series import dicom_series_in
from ..core.transfer_function import PRESET_LABELS
from ..core.vdb_placement import VDB_FORMAT, is_vdb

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
    labels: bpy.props.EnumProperty(
        name="Label Map",
        description="A segmentation of integer IDs: never interpolated, a colour per label",
        items=[
            ("AUTO", "As the File Says", "A label map where the file says so (a NIfTI label intent)"),
            ("YES", "Label Map", "Integer IDs, a colour per label"),
            ("NO", "Values", "A scalar field, with a transfer function"),
        ],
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
            labels={"AUTO": None, "YES": True, "NO": False}[self.labels],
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
            note += (
                f"; time step {read.volumes[0].time_step} of {steps} (0..{steps - 1}: Time Step imports another, "
                "Import > VolViz > Volume Series all of them as a sequence)"
            )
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


_series_cache: dict = {}  # folder -> (its modification time, the enum items of its series)


def _dicom_folder(filepath: str) -> Path | None:
    path = Path(bpy.path.abspath(filepath)) if filepath else None
    if path is None:
        return None
    return path if path.is_dir() else path.parent if path.parent.is_dir() else None


def _series_items(self, context):
    """The series of the chosen file's folder (cached per folder and its change time): the
    dialog lists them to pick one, as ``volviz info`` does."""
    items = [("", "The File's Series", "The series of the chosen file (a folder's only series)")]
    folder = _dicom_folder(self.filepath)
    if folder is None:
        return items
    try:
        stamp = folder.stat().st_mtime_ns
        cached = _series_cache.get(folder)
        if cached is None or cached[0] != stamp:
            found = [
                (
                    summary.uid,
                    f"{summary.modality or '?'} {summary.description or 'no description'} ({summary.slices} slices)",
                    summary.uid,
                )
                for summary in dicom_series_in(folder)
            ]
            _series_cache[folder] = cached = (stamp, found)
    except (OSError, VolVizError):
        return items
    return items + cached[1]


class VOLVIZ_OT_import_dicom(ImportGridBase, bpy.types.Operator):
    """Import a DICOM series (a folder, or one of its files) or one multi-frame file (enhanced CT/MR, RT dose)"""

    bl_idname = "volviz.import_dicom"
    bl_label = "Import DICOM Series (VolViz)"
    format_name = "dicom"
    filename_ext = ".dcm"
    filter_glob: bpy.props.StringProperty(default="*.dcm;*", options={"HIDDEN"})
    series_uid: bpy.props.EnumProperty(
        name="Series",
        description="Which series of the folder to import (a folder of several series lists them here)",
        items=_series_items,
    )

    def format_options(self) -> dict:
        options = super().format_options()
        if self.series_uid:
            options["series_uid"] = self.series_uid
        return options


class VOLVIZ_OT_import_ome_zarr(ImportGridBase, bpy.types.Operator):
    """Import an OME-Zarr image (its .zarr folder, or the zarr.json / .zattrs in it): one level, a
    volume per channel"""

    bl_idname = "volviz.import_ome_zarr"
    bl_label = "Import OME-Zarr (VolViz)"
    format_name = "ome_zarr"
    filename_ext = ".zarr"
    filter_glob: bpy.props.StringProperty(default="*.zarr;zarr.json;.zattrs", options={"HIDDEN"})
    level: bpy.props.IntProperty(
        name="Level",
        description="The multiscale level to import, 0 = the finest (each next one is coarser)",
        min=0,
        default=0,
    )

    def format_options(self) -> dict:
        options = super().format_options()
        if self.level:
            options["level"] = self.level
        return options


# A generic import (format from the extension), one per registered format
# (raw and DICOM have their own, with their options), and OpenVDB.
VOLVIZ_OT_import_grid = _operator_for("grid", "Volume Grid", GRID_EXTENSIONS, None)
classes = (
    VOLVIZ_OT_import_grid,
    *(
        {"dicom": VOLVIZ_OT_import_dicom, "ome_zarr": VOLVIZ_OT_import_ome_zarr}.get(f.name)
        or _operator_for(f.name, f.label, f.extensions, f.name)
        for f in FORMATS.values()
        if f.name != "raw"
    ),
    _operator_for(VDB_FORMAT, "OpenVDB", (".vdb",), VDB_FORMAT),
    *((VOLVIZ_OT_import_raw,) if "raw" in FORMATS else ()),
)


def menu_import(self, context):
    for cls in classes:
        self.layout.operator(cls.bl_idname, text=cls.bl_label.removeprefix("Import ").removesuffix(" (VolViz)"))
