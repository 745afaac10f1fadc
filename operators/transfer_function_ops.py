"""Operators that edit an object's transfer function: points, bands, files."""

from __future__ import annotations

import json
from pathlib import Path

import bpy
from bpy_extras.io_utils import ExportHelper, ImportHelper

from ..addon.bridge.tf_settings import bulk_edit, label_preset, transfer_function_of
from ..addon.bridge.tf_widgets import ensure_editor
from ..addon.bridge.volume_object import active_volume, load_transfer_function_file
from ..addon.ui.tf_editor import after_edit
from ..addon.ui.volume_operators import OnActiveVolume
from ..core.errors import VolVizError

COLLECTIONS = [
    ("color_points", "Colour", "A colour control point"),
    ("extinction_points", "Extinction", "An extinction control point"),
    ("bands", "Band", "A feature band"),
]


class VOLVIZ_OT_tf_add(OnActiveVolume, bpy.types.Operator):
    """Add a control point or a feature band to the active volume's transfer function"""

    bl_idname = "volviz.tf_add"
    bl_label = "Add"
    bl_options = {"REGISTER", "UNDO"}
    collection: bpy.props.EnumProperty(name="What", description="Which list to add to", items=COLLECTIONS)

    def execute(self, context):
        obj = active_volume(context)
        settings = obj.volviz
        items = getattr(settings, self.collection)
        with bulk_edit():
            item = items.add()
            if self.collection == "bands":
                settings.use_bands = True
            else:
                # Midway between the last two points, so the TF does not change shape.
                positions = sorted(p.position for p in items if p != item)
                item.position = 0.5 * (positions[-1] + positions[-2]) if len(positions) > 1 else 0.5
                tf = transfer_function_of(settings) if len(items) > 1 else None
                if tf is not None and self.collection == "color_points":
                    item.color = tuple(tf.color_at(item.position))
                elif tf is not None:
                    item.extinction = float(tf.extinction_at(item.position) / max(settings.max_extinction, 1e-30))
            label_preset(settings)
        after_edit(obj)
        return {"FINISHED"}


class VOLVIZ_OT_tf_remove(OnActiveVolume, bpy.types.Operator):
    """Remove a control point or a feature band"""

    bl_idname = "volviz.tf_remove"
    bl_label = "Remove"
    bl_options = {"REGISTER", "UNDO"}
    collection: bpy.props.EnumProperty(name="What", description="Which list to remove from", items=COLLECTIONS)
    index: bpy.props.IntProperty(name="Index", description="Which entry", min=0)

    def execute(self, context):
        obj = active_volume(context)
        items = getattr(obj.volviz, self.collection)
        if self.collection != "bands" and len(items) <= 1:
            self.report({"ERROR"}, "a transfer function needs at least one point")
            return {"CANCELLED"}
        items.remove(self.index)
        after_edit(obj)
        return {"FINISHED"}


class VOLVIZ_OT_tf_fit_range(OnActiveVolume, bpy.types.Operator):
    """Set Min and Max to percentiles of the data (default its robust range, 0.5th to 99.5th)"""

    bl_idname = "volviz.tf_fit_range"
    bl_label = "Fit Range to Data"
    bl_options = {"REGISTER", "UNDO"}
    low: bpy.props.FloatProperty(
        name="Low Percentile", description="Percentile mapped to Min", min=0.0, max=100.0, default=0.5
    )
    high: bpy.props.FloatProperty(
        name="High Percentile", description="Percentile mapped to Max", min=0.0, max=100.0, default=99.5
    )

    def execute(self, context):
        from ..addon.bridge.vdb_read import read_vdb
        from ..core.value_statistics import percentile_range

        obj = active_volume(context)
        try:
            volume = read_vdb(bpy.path.abspath(obj.data.filepath), obj.volviz.field_name or None)[0]
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        with bulk_edit():
            obj.volviz.value_min, obj.volviz.value_max = percentile_range(volume, self.low, self.high)
        after_edit(obj)
        return {"FINISHED"}


class VOLVIZ_OT_tf_save(OnActiveVolume, bpy.types.Operator, ExportHelper):
    """Save the active volume's transfer function as a JSON file (for other objects or --tf)"""

    bl_idname = "volviz.tf_save"
    bl_label = "Save Transfer Function"
    bl_options = {"REGISTER"}  # writes a file, changes nothing to undo
    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        settings = active_volume(context).volviz
        try:
            tf = transfer_function_of(settings)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        data = tf.as_dict()
        if settings.use_bands:  # kept so the bands stay editable after loading
            data["bands"] = [
                {
                    "centre": b.centre,
                    "width": b.width,
                    "hue_scale": b.hue_scale,
                    "hue_shift": b.hue_shift,
                    "opacity": b.opacity,
                }
                for b in settings.bands
            ]
            data["max_extinction"] = settings.max_extinction
        Path(self.filepath).write_text(json.dumps(data, indent=2) + "\n")
        return {"FINISHED"}


class VOLVIZ_OT_tf_load(OnActiveVolume, bpy.types.Operator, ImportHelper):
    """Load a transfer function JSON file onto the active volume"""

    bl_idname = "volviz.tf_load"
    bl_label = "Load Transfer Function"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".json"
    filter_glob: bpy.props.StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        obj = active_volume(context)
        try:
            load_transfer_function_file(obj, self.filepath)
        except (VolVizError, KeyError, TypeError, ValueError) as err:
            self.report({"ERROR"}, f"{self.filepath}: {err}")
            return {"CANCELLED"}
        after_edit(obj)  # the ramp and curve show the file's points
        return {"FINISHED"}


class VOLVIZ_OT_tf_editor(OnActiveVolume, bpy.types.Operator):
    """Edit the transfer function with Blender's colour ramp and curve widgets (for volumes
    made before the widgets existed)"""

    bl_idname = "volviz.tf_editor"
    bl_label = "Edit with Ramp and Curve"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        ensure_editor(active_volume(context))
        return {"FINISHED"}


classes = (
    VOLVIZ_OT_tf_editor,
    VOLVIZ_OT_tf_add,
    VOLVIZ_OT_tf_remove,
    VOLVIZ_OT_tf_fit_range,
    VOLVIZ_OT_tf_save,
    VOLVIZ_OT_tf_load,
)
