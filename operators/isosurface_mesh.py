"""Isosurface to Mesh: the preview's isosurface as a mesh Cycles and EEVEE render (``addon.isosurface_mesh``)."""

from __future__ import annotations

import bpy

from ..addon.isosurface_mesh import make_isosurface
from ..core.errors import VolVizError


class VOLVIZ_OT_isosurface_mesh(bpy.types.Operator):
    """Make the active volume's isosurface a mesh that Cycles and EEVEE render (it follows the Threshold)"""

    bl_idname = "volviz.isosurface_mesh"
    bl_label = "Isosurface to Mesh"
    bl_options = {"REGISTER", "UNDO"}

    hide_volume: bpy.props.BoolProperty(
        name="Hide Volume in Renders",
        description="Render the surface alone, as the preview's isosurface mode shows it",
        default=True,
    )

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "VOLUME" and obj.volviz.is_volume

    def execute(self, context):
        try:
            mesh_obj = make_isosurface(context.active_object, self.hide_volume)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        threshold = context.active_object.volviz.iso_value
        self.report({"INFO"}, f"Isosurface mesh '{mesh_obj.name}' at threshold {threshold:g}")
        return {"FINISHED"}


classes = (VOLVIZ_OT_isosurface_mesh,)
