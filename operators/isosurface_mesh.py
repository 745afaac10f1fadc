"""Isosurface to Mesh: the preview's isosurface as a mesh Cycles and EEVEE render (``addon.bridge.isosurface_mesh``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.isosurface_mesh import isosurfaces_of, make_isosurface
from ..core.errors import VolVizError


class VOLVIZ_OT_isosurface_mesh(bpy.types.Operator):
    """Make the active volume's isosurfaces meshes that Cycles and EEVEE render (they follow the
    Threshold and More Isosurfaces)"""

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
        count = len(isosurfaces_of(context.active_object))
        more = f" and {count - 1} more" if count > 1 else ""
        self.report({"INFO"}, f"Isosurface mesh '{mesh_obj.name}' at threshold {threshold:g}{more}")
        return {"FINISHED"}


classes = (VOLVIZ_OT_isosurface_mesh,)
