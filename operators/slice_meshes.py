"""Slices to Meshes: the preview's slices as planes Cycles and EEVEE render (``addon.bridge.slice_meshes``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.slice_meshes import make_slices
from ..addon.bridge.volume_object import active_volume
from ..addon.ui.volume_operators import MeshesForRenders


class VOLVIZ_OT_slice_meshes(MeshesForRenders, bpy.types.Operator):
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
        obj = active_volume(context)
        return obj is not None and obj.volviz.slices != "none"

    def make(self, obj) -> str:
        return f"{len(make_slices(obj))} slice plane(s) for '{obj.name}'"


classes = (VOLVIZ_OT_slice_meshes,)
