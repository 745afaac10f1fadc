"""The viewport draw handler: every visible VolViz volume through the GPU ray-marcher."""

from __future__ import annotations

import bpy
import numpy as np

from ...addon.preview_settings import PreviewSettings
from ...gpu_shaders.raymarch import draw_volume
from . import preview_cache

_handle = None


def _preview_objects(context):
    return [
        obj
        for obj in context.visible_objects
        if obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.show_preview
    ]


def draw_volumes() -> None:
    """POST_VIEW callback. Costs one list scan when no VolViz volume is visible."""
    import gpu

    context = bpy.context
    objects = _preview_objects(context)
    if not objects or context.region_data is None:
        return
    rv3d = context.region_data
    view = np.array(rv3d.view_matrix)
    projection = np.array(rv3d.window_matrix)
    eye = np.linalg.inv(view)[:3, 3]
    # Premultiplied "over" compositing: farthest volume first.
    objects.sort(key=lambda o: -np.linalg.norm(np.array(o.matrix_world.translation) - eye))
    gpu.state.blend_set("ALPHA_PREMULT")
    gpu.state.depth_mask_set(False)
    for obj in objects:
        resources = preview_cache.resources_for(obj)
        if resources is None:
            continue
        settings = PreviewSettings(samples_per_voxel=obj.volviz.samples_per_voxel)
        draw_volume(resources, np.array(obj.matrix_world), view, projection, settings)
    gpu.state.blend_set("NONE")


def register_draw_handler():
    global _handle
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw_volumes, (), "WINDOW", "POST_VIEW")


def unregister_draw_handler():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    preview_cache.clear()
