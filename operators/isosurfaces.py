"""Add / Remove Isosurface: more surfaces of the active volume drawn together in the
preview's iso mode (``volviz.more_isosurfaces``), each a threshold, colour and opacity."""

from __future__ import annotations

import bpy

from ..addon.bridge import isosurface_mesh
from ..addon.bridge.object_settings import MAX_MORE_ISOSURFACES
from ..addon.bridge.tf_settings import transfer_function_of
from ..addon.ui.volume_operators import OnActiveVolume, RemoveByIndex


class VOLVIZ_OT_add_isosurface(OnActiveVolume, bpy.types.Operator):
    """Draw one more isosurface of the active volume (half way from the threshold to the data's
    maximum, in the transfer function's colour there); make the outer ones see-through with
    their opacity"""

    bl_idname = "volviz.add_isosurface"
    bl_label = "Add Isosurface"

    def execute(self, context):
        obj = context.active_object
        settings = obj.volviz
        if len(settings.more_isosurfaces) >= MAX_MORE_ISOSURFACES:
            self.report({"ERROR"}, f"'{obj.name}' has {MAX_MORE_ISOSURFACES + 1} isosurfaces, the most it can take")
            return {"CANCELLED"}
        last = settings.more_isosurfaces[-1].value if settings.more_isosurfaces else settings.iso_value
        top = settings.data_max if settings.data_max > last else last + 1.0
        item = settings.more_isosurfaces.add()
        item.value = 0.5 * (last + top)
        item.color = tuple(float(c) for c in transfer_function_of(settings).classify([item.value])[0][0])
        self.report({"INFO"}, f"isosurface {len(settings.more_isosurfaces) + 1} of '{obj.name}' at {item.value:g}")
        return {"FINISHED"}


class VOLVIZ_OT_remove_isosurface(RemoveByIndex, bpy.types.Operator):
    """Stop drawing one of the active volume's More Isosurfaces"""

    bl_idname = "volviz.remove_isosurface"
    bl_label = "Remove Isosurface"
    index: bpy.props.IntProperty(name="Index", description="Which of More Isosurfaces", min=0)

    collection, noun = "more_isosurfaces", "isosurface"

    def after_remove(self, obj) -> None:
        isosurface_mesh.sync(obj)  # its mesh, if made, goes with it


classes = (VOLVIZ_OT_add_isosurface, VOLVIZ_OT_remove_isosurface)
