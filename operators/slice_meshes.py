"""Slices to Meshes: the preview's slices as planes Cycles and EEVEE render (``addon.bridge.slice_meshes``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.slice_meshes import make_slices
from ..core.errors import VolVizError


class VOLVIZ_OT_slice_meshes(bpy.types.Operator):
    """Make the active volume's slices planes that Cycles and EEVEE render (rebuilt when the slices change)"""

    bl_idname = "volviz.slice_meshes"
    bl_label = "Slices to Meshes"
    bl_options = {"REGISTER", "UNDO"}

    hide_volume: bpy.props.BoolProperty(
        name="Hide Volume in Renders",
        description="Render the slices alone (the preview draws them over the volume)",
        default=False,
    )

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.slices != "none"

    def execute(self, context):
        obj = context.active_object
        try:
            made = make_slices(obj)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        if self.hide_volume:
            obj.hide_render = True
        self.report({"INFO"}, f"{len(made)} slice plane(s) for '{obj.name}'")
        return {"FINISHED"}


classes = (VOLVIZ_OT_slice_meshes,)
