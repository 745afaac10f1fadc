"""The frame-change handler.

* Animated settings render: keyframes and drivers on a volume's transfer function
  (range, points, extinction, style) change its ``volviz`` settings on every frame,
  but a material is derived from them only when an edit calls back; so on every new
  frame (the viewport's, F12's Render Animation, ``volviz render --frames``) each
  animated volume whose transfer function differs from the one its material was built
  from gets its material rebuilt. A volume without keyframes or drivers is passed over.
* EEVEE's froxels: before each frame an EEVEE render makes, fitted to the volumes at that
  render's size and camera (``on_render_pre``), in a scene VolViz set up for EEVEE.
* Volume movies: it asks the prefetcher (``step_prefetch``) for the steps ahead in the
  direction of play and schedules their upload (``preview_cache``), so the drawing
  thread finds them ready."""

from __future__ import annotations

import bpy

from ..bridge import preview_cache, step_prefetch
from ..bridge.eevee_render import fit_volumetrics
from ..bridge.object_material import material_inputs, refresh_material
from ..bridge.render_setup import engine_of
from ..bridge.scene_setup import volume_corners
from ..bridge.step_prefetch import PREFETCHER, note_frame, upcoming_keys
from ..bridge.volume_object import is_previewed, is_volviz_volume

# object session_uid -> the material inputs (field, TF, style, anisotropy, clip box) last applied.
_applied: dict = {}


def refresh_animated_materials(scene, depsgraph=None) -> int:
    """Rebuild the material of each VolViz volume whose settings moved since its material
    was last built (by this handler); the number rebuilt.

    The settings are read from ``depsgraph``'s evaluated objects where one is given: a
    render's depsgraph is not the viewport's, and animation evaluated there is not written
    back to the original objects. Blender evaluates the depsgraph again when a frame-change
    handler changed data, so the rebuilt material is the one this frame renders with."""
    rebuilt = 0
    for obj in scene.objects:
        if not is_volviz_volume(obj) or not _animated(obj):
            continue  # an edit by hand rebuilds the material through its update callback
        settings = obj.evaluated_get(depsgraph).volviz if depsgraph is not None else None
        inputs = material_inputs(obj, settings)
        if inputs is None or _applied.get(obj.session_uid) == inputs:
            continue
        refresh_material(obj, inputs)
        _applied[obj.session_uid] = inputs
        rebuilt += 1
    return rebuilt


def _animated(obj) -> bool:
    """Whether keyframes or drivers may move the object's ``volviz`` settings, or a
    sequence's boxes may change with the step shown (its material's clip box and bounds
    follow them, ``object_material.clip_of``)."""
    if obj.data.is_sequence:
        return True
    animation = obj.animation_data
    if animation is None:
        return False
    if any(d.data_path.startswith("volviz.") for d in animation.drivers):
        return True
    return animation.action is not None


@bpy.app.handlers.persistent
def on_frame_change(scene, depsgraph=None) -> None:
    refresh_animated_materials(scene, depsgraph)
    if bpy.app.background and not step_prefetch.PREFETCH_WITHOUT_WINDOW:
        return
    direction = note_frame(scene)
    frame = scene.frame_current
    sequences = [obj for obj in scene.objects if is_previewed(obj) and obj.data.is_sequence]
    for obj in sequences:
        PREFETCHER.request(upcoming_keys(obj, frame, direction, (scene.frame_start, scene.frame_end)))
    if sequences and not bpy.app.background:
        preview_cache.schedule_upload_ahead()


@bpy.app.handlers.persistent
def on_render_pre(scene, *args) -> None:
    """EEVEE's froxels fitted to the VolViz volumes before each frame renders, at the render's
    own size and camera (a scene set up for EEVEE by VolViz: ``Scene.volviz_fit_eevee``)."""
    if scene.volviz_fit_eevee and engine_of(scene) == "eevee" and volume_corners(scene) is not None:
        fit_volumetrics(scene)


def register_handler() -> None:
    if on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(on_frame_change)
    if on_render_pre not in bpy.app.handlers.render_pre:
        bpy.app.handlers.render_pre.append(on_render_pre)


def unregister_handler() -> None:
    if on_render_pre in bpy.app.handlers.render_pre:
        bpy.app.handlers.render_pre.remove(on_render_pre)
    if on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(on_frame_change)
    PREFETCHER.clear()
    _applied.clear()
