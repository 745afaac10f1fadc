"""Add Clip Plane: an Empty whose local XY plane cuts the active volume (``volviz.clip_plane``)."""

from __future__ import annotations

import bpy
import numpy as np


class VOLVIZ_OT_add_clip_plane(bpy.types.Operator):
    """Cut the active volume with a plane (an Empty at its centre; its arrow points to the side kept)"""

    bl_idname = "volviz.add_clip_plane"
    bl_label = "Add Clip Plane"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "VOLUME" and obj.volviz.is_volume

    def execute(self, context):
        volume_obj = context.active_object
        context.view_layer.update()  # a Volume's bounds are known once its grids are loaded
        m = np.array(volume_obj.matrix_world)
        corners = np.array([tuple(c) for c in volume_obj.bound_box]) @ m[:3, :3].T + m[:3, 3]
        plane = bpy.data.objects.new(f"{volume_obj.name} Clip Plane", None)
        plane.empty_display_type = "SINGLE_ARROW"
        plane.empty_display_size = float(0.5 * np.ptp(corners, axis=0).max()) or 1.0
        plane.location = tuple(corners.mean(axis=0))
        for collection in volume_obj.users_collection:
            collection.objects.link(plane)
        settings = volume_obj.volviz
        settings.clip_plane = plane
        settings.use_clip_plane = True
        self.report({"INFO"}, f"'{plane.name}' cuts '{volume_obj.name}': move or rotate it (its arrow: the side kept)")
        return {"FINISHED"}


classes = (VOLVIZ_OT_add_clip_plane,)
