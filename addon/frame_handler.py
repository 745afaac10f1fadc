"""The frame-change handler of volume movies: on each new frame it asks the
prefetcher (``step_prefetch``) for the steps ahead in the direction of play and
schedules their upload (``preview_cache``), so the drawing thread finds them ready."""

from __future__ import annotations

import bpy

from . import preview_cache, step_prefetch
from .step_prefetch import PREFETCHER, note_frame, upcoming_keys
from .volume_object import is_previewed


@bpy.app.handlers.persistent
def on_frame_change(scene, depsgraph=None) -> None:
    if bpy.app.background and not step_prefetch.PREFETCH_WITHOUT_WINDOW:
        return
    direction = note_frame(scene)
    frame = scene.frame_current
    sequences = [obj for obj in scene.objects if is_previewed(obj) and obj.data.is_sequence]
    for obj in sequences:
        PREFETCHER.request(upcoming_keys(obj, frame, direction, (scene.frame_start, scene.frame_end)))
    if sequences and not bpy.app.background:
        preview_cache.schedule_upload_ahead()


def register_handler() -> None:
    if on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(on_frame_change)


def unregister_handler() -> None:
    if on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(on_frame_change)
    PREFETCHER.clear()
