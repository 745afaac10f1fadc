"""GPU copies of the volumes the viewport preview draws, one per object.

Loaded lazily from the object's VDB file on first draw, at the finest level
the GPU holds, and kept until the file or the grid changes. A
transfer-function edit only re-uploads the small LUT texture: each draw
compares the object's current TF with the one on the GPU.

Volume movies are double-buffered: besides the step shown, the next one (in the
direction of playback) is uploaded ahead as soon as the background thread has
decoded it, by a main-thread timer between frames (``upload_ahead``), so the
frame change only swaps textures.
"""

from __future__ import annotations

import time

import bpy

from ...gpu_shaders.raymarch import VolumeResources
from ...gpu_shaders.volume_fit import fit_to_gpu
from ...operators.vdb_files import read_vdb
from ...operators.volume_object import transfer_function_of, volume_file_at
from ..errors import VolVizError
from .step_prefetch import PREFETCHER, STATS, playback_direction, upcoming_keys

# object session_uid -> (key, VolumeResources or None when loading failed)
_cache: dict = {}
# object session_uid -> (key, VolumeResources): a sequence's next step, uploaded ahead
_ahead: dict = {}
UPLOAD_AHEAD_POLL_S = 0.01  # how often the timer looks for a newly decoded step


def _key(obj):
    """The file shown now (a sequence's numbered file follows the frame) and the field."""
    return (str(volume_file_at(obj)), obj.volviz.field_name)


def resources_for(obj) -> VolumeResources | None:
    """The object's GPU volume with its current TF, or None when its file or TF is unusable."""
    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return None  # e.g. Min >= Max while typing
    key = _key(obj)
    entry = _cache.get(obj.session_uid)
    if entry is None or entry[0] != key:
        try:
            if key[0] == "None":
                raise VolVizError("no file at this frame (outside the sequence)", element=obj.name)
            ahead = _ahead.pop(obj.session_uid, None)
            if not obj.data.is_sequence:
                volume, level = fit_to_gpu(read_vdb(key[0], obj.volviz.field_name or None)[0])
                resources = VolumeResources.create(volume, tf)
            elif ahead is not None and ahead[0] == key:
                STATS.frames += 1
                STATS.uploaded_ahead += 1  # uploaded between frames: the frame change only swaps
                _, resources, level = ahead
            else:
                # A movie: the step was (or is being) decoded ahead by the frame handler.
                STATS.frames += 1
                step = PREFETCHER.take(key)
                resources, level = _upload(step, tf), step.level
            entry = (key, resources)
            if obj.volviz.preview_level != level:
                obj.volviz.preview_level = level
        except VolVizError as err:
            print(f"VolViz preview: {obj.name}: {err}")
            entry = (key, None)
        _cache[obj.session_uid] = entry
    resources = entry[1]
    if resources is not None and resources.tf != tf:
        resources.set_transfer_function(tf)
    return resources


def _upload(step, tf) -> VolumeResources:
    t = time.perf_counter()
    resources = VolumeResources.create(step.volume, tf)
    resources.brick_ranges = step.brick_ranges  # taken by the decoding thread
    STATS.upload_s = time.perf_counter() - t
    return resources


def upload_ahead(obj) -> bool | None:
    """Upload a sequence's next step (in the direction of playback) if it is decoded and
    not on the GPU yet. True: uploaded now; False: nothing to do; None: still decoding."""
    if not obj.data.is_sequence or obj.session_uid not in _cache:
        return False
    scene = bpy.context.scene
    upcoming = upcoming_keys(obj, scene.frame_current, playback_direction(), (scene.frame_start, scene.frame_end))
    if not upcoming:
        return False
    key = upcoming[0]
    ahead = _ahead.get(obj.session_uid)
    if (ahead is not None and ahead[0] == key) or _cache[obj.session_uid][0] == key:
        return False
    step = PREFETCHER.peek(key)
    if step is None:
        return None
    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return False
    _ahead[obj.session_uid] = (key, _upload(step, tf), step.level)  # replaces (frees) an older one
    return True


def _upload_ahead_timer():
    """Main-thread timer while a movie plays: uploads each previewed sequence's next step."""
    pending = False
    for obj in bpy.context.scene.objects:
        if obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.show_preview:
            pending |= upload_ahead(obj) is None
    return UPLOAD_AHEAD_POLL_S if pending else None


def schedule_upload_ahead() -> None:
    """Called on a frame change: look for the next steps to upload between frames."""
    if not bpy.app.timers.is_registered(_upload_ahead_timer):
        bpy.app.timers.register(_upload_ahead_timer, first_interval=0.0)


def shown_shape(obj) -> tuple | None:
    """The grid shape the preview draws for ``obj`` if it is loaded already (never loads)."""
    entry = _cache.get(obj.session_uid)
    if entry is None or entry[1] is None:
        return None
    return tuple(entry[1].volume.shape)


def clear() -> None:
    _cache.clear()
    _ahead.clear()
    if bpy.app.timers.is_registered(_upload_ahead_timer):
        bpy.app.timers.unregister(_upload_ahead_timer)
