"""The viewport draw handler: every visible VolViz volume through the GPU ray-marcher.

The handler reads the view and projection at draw time (so each eye of a
stereo view gets its own rays), stops rays at the scene's depth, and draws
with a coarse step while the view moves or the animation plays (a volume
movie), refining once the view has been still for REFINE_AFTER seconds or
playback stops (the seed system's "dynamic refinement").
"""

from __future__ import annotations

import time

import bpy
import numpy as np

from ...gpu_shaders import raymarch
from ..bridge import preview_cache
from ..bridge.object_settings import preview_settings_of
from ..bridge.preview_render import draw_with_slices
from ..bridge.volume_object import is_previewed

REFINE_AFTER = 0.3  # seconds of a still view before the fine step is drawn

_handle = None
_motion = {"view": None, "changed": 0.0, "timer": False}


def _preview_objects(context):
    return [obj for obj in context.visible_objects if is_previewed(obj)]


def _view_is_moving(view: np.ndarray) -> bool:
    now = time.monotonic()
    if _motion["view"] is None or not np.array_equal(_motion["view"], view):
        _motion["view"], _motion["changed"] = view.copy(), now
        if not _motion["timer"]:
            _motion["timer"] = True
            bpy.app.timers.register(_refine, first_interval=REFINE_AFTER)
    return now - _motion["changed"] < REFINE_AFTER


def _tag_3d_views() -> None:
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def _refine():
    """Timer: once the view is still, redraw the 3D views at the fine step."""
    if time.monotonic() - _motion["changed"] < REFINE_AFTER:
        return REFINE_AFTER  # still moving: check again
    _motion["timer"] = False
    _tag_3d_views()
    return None


def _playing(context) -> bool:
    screen = context.screen
    return screen is not None and screen.is_animation_playing


@bpy.app.handlers.persistent
def _on_playback_stopped(scene, depsgraph=None) -> None:
    """Playback ended: redraw at the fine step."""
    if not bpy.app.background:
        _tag_3d_views()


def _scene_depth(region):
    """The viewport's depth buffer as a texture (opaque geometry cuts the rays)."""
    import gpu

    framebuffer = gpu.state.active_framebuffer_get()
    depth = framebuffer.read_depth(0, 0, region.width, region.height)
    depth.dimensions = region.width * region.height
    return raymarch.depth_texture_from(np.array(depth, dtype=np.float32).reshape(region.height, region.width))


def _drawable(objects, interactive: bool):
    """(object, (resources, object_to_world, settings)) for each object whose volume loads."""
    for obj in objects:
        resources = preview_cache.resources_for(obj)
        if resources is not None:
            yield obj, (resources, np.array(obj.matrix_world), preview_settings_of(obj, resources.volume, interactive))


def draw_items(objects, interactive: bool):
    """(resources, object_to_world, settings) for each drawable object: what both
    the viewport and offscreen renders hand to ``raymarch.draw_volumes``."""
    return [item for _, item in _drawable(objects, interactive)]


def draw_volumes() -> None:
    """POST_VIEW callback. Costs one list scan when no VolViz volume is visible."""
    context = bpy.context
    objects = _preview_objects(context)
    if not objects or context.region_data is None:
        return
    rv3d = context.region_data
    view = np.array(rv3d.view_matrix)
    projection = np.array(rv3d.window_matrix)
    drawable = list(_drawable(objects, _view_is_moving(view) or _playing(context)))
    if not drawable:
        return
    depth = _scene_depth(context.region) if any(obj.volviz.use_scene_depth for obj in objects) else None
    draw_with_slices(drawable, view, projection, depth)


def register_draw_handler():
    global _handle
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw_volumes, (), "WINDOW", "POST_VIEW")
    if _on_playback_stopped not in bpy.app.handlers.animation_playback_post:
        bpy.app.handlers.animation_playback_post.append(_on_playback_stopped)


def unregister_draw_handler():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    if _on_playback_stopped in bpy.app.handlers.animation_playback_post:
        bpy.app.handlers.animation_playback_post.remove(_on_playback_stopped)
    if bpy.app.timers.is_registered(_refine):
        bpy.app.timers.unregister(_refine)
    _motion.update(view=None, timer=False)
    preview_cache.clear()
