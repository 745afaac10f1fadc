"""Add / Remove Clip Plane: Empties whose local XY planes cut the active volume (the first in
``volviz.clip_plane``, up to five more in ``volviz.more_clip_planes``)."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.bridge.clip_planes import MAX_PLANE_OBJECTS, attach_clip_plane, clip_plane_objects
from ..addon.bridge.object_material import refresh_material
from ..addon.bridge.volume_object import box_corners
from ..addon.ui.volume_operators import OnActiveVolume, RemoveByIndex


class VOLVIZ_OT_add_clip_plane(OnActiveVolume, bpy.types.Operator):
    """Cut the active volume with a plane (an Empty at its centre; its arrow points to the side kept)"""

    bl_idname = "volviz.add_clip_plane"
    bl_label = "Add Clip Plane"

    def execute(self, context):
        volume_obj = context.active_object
        settings = volume_obj.volviz
        first_free = settings.clip_plane is None or not settings.use_clip_plane
        if not first_free and len(clip_plane_objects(settings)) >= MAX_PLANE_OBJECTS:
            self.report({"ERROR"}, f"'{volume_obj.name}' has {MAX_PLANE_OBJECTS} clip planes, the most it can take")
            return {"CANCELLED"}
        plane = empty_at_centre(context, volume_obj, f"{volume_obj.name} Clip Plane")
        attach_clip_plane(volume_obj, plane)
        self.report({"INFO"}, f"'{plane.name}' cuts '{volume_obj.name}': move or rotate it (its arrow: the side kept)")
        return {"FINISHED"}


def empty_at_centre(context, volume_obj, name: str):
    """A single-arrow Empty at the volume's centre, half its size, in its collections."""
    context.view_layer.update()  # a Volume's bounds are known once its grids are loaded
    corners = box_corners(volume_obj)
    empty = bpy.data.objects.new(name, None)
    empty.empty_display_type = "SINGLE_ARROW"
    empty.empty_display_size = float(0.5 * np.ptp(corners, axis=0).max()) or 1.0
    empty.location = tuple(corners.mean(axis=0))
    for collection in volume_obj.users_collection:
        collection.objects.link(empty)
    return empty


class VOLVIZ_OT_add_slice_plane(OnActiveVolume, bpy.types.Operator):
    """Slice the active volume along a plane in any orientation (an Empty at its centre: move
    and rotate it; the slice is its local XY plane)"""

    bl_idname = "volviz.add_slice_plane"
    bl_label = "Add Slice Plane"

    def execute(self, context):
        volume_obj = context.active_object
        settings = volume_obj.volviz
        settings.slice_plane = empty_at_centre(context, volume_obj, f"{volume_obj.name} Slice Plane")
        settings.slices = "plane"
        self.report({"INFO"}, f"'{settings.slice_plane.name}' slices '{volume_obj.name}': move or rotate it")
        return {"FINISHED"}


class VOLVIZ_OT_remove_clip_plane(RemoveByIndex, bpy.types.Operator):
    """Stop cutting the active volume with one of its More Clip Planes (the Empty stays)"""

    bl_idname = "volviz.remove_clip_plane"
    bl_label = "Remove Clip Plane"
    index: bpy.props.IntProperty(name="Index", description="Which of More Clip Planes", min=0)

    collection, noun = "more_clip_planes", "clip plane"

    def after_remove(self, obj) -> None:
        refresh_material(obj)


classes = (VOLVIZ_OT_add_clip_plane, VOLVIZ_OT_remove_clip_plane, VOLVIZ_OT_add_slice_plane)
