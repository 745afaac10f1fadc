"""GPU copies of the volumes the viewport preview draws, one per object.

Loaded lazily from the object's VDB file on first draw, at the finest level
the GPU holds, and kept until the file or the grid changes. A
transfer-function edit only re-uploads the small LUT texture: each draw
compares the object's current TF with the one on the GPU.

Volume movies keep their steps on the GPU by file: the one or two the frame shows
(two when a slow-motion frame blends the steps around it) and the next one in the
direction of playback, uploaded ahead as soon as the background thread has decoded it,
by a main-thread timer between frames (``upload_ahead``), so a frame change only
swaps textures. Steps already shown stay on the GPU, least recently used dropped
first, while they fit ``STEP_TEXTURE_BUDGET`` (at least ``MIN_STEPS_ON_GPU`` of them):
a movie that fits is uploaded once and then plays by swaps alone.
"""

from __future__ import annotations

import time
from collections import OrderedDict

import bpy

from ...core.errors import VolVizError
from ...gpu_shaders.raymarch import VolumeResources
from .preview_render import preview_resources
from .sequence_frames import steps_shown_at
from .step_prefetch import PREFETCHER, STATS, playback_direction, upcoming_keys
from .tf_settings import transfer_function_of
from .vdb_read import read_vdb_preview
from .volume_object import is_previewed

# object session_uid -> (key, VolumeResources or None when loading failed): what the draw shows
_cache: dict = {}
# object session_uid -> OrderedDict (file, field) -> [VolumeResources, level, shown yet]:
# a sequence's steps on the GPU, least recently used first
_steps: dict = {}
MIN_STEPS_ON_GPU = 3  # the two a blended frame shows and the next one
STEP_TEXTURE_BUDGET = 1 << 30  # bytes of step textures a sequence keeps on the GPU (at least the minimum)
UPLOAD_AHEAD_POLL_S = 0.01  # how often the timer looks for a newly decoded step


def _key(obj):
    """What the draw shows now: the files (a sequence's follow the frame), the blend weight
    of the second (slow motion), and the field."""
    files, w = steps_shown_at(obj)
    return (tuple(str(f) for f in files), w, obj.volviz.field_name, obj.volviz.texture_precision, obj.volviz.log_scale)


def _step(obj, key, tf) -> tuple[VolumeResources, int]:
    """One step of a sequence on the GPU: uploaded ahead (a swap), or taken from the
    decoding thread (waiting for it is a stall) and uploaded now."""
    steps = _steps.setdefault(obj.session_uid, OrderedDict())
    entry = steps.get(key)
    if entry is not None:
        steps.move_to_end(key)
        if not entry[2]:
            STATS.uploaded_ahead += 1  # uploaded between frames: the frame change only swaps
            entry[2] = True
        return entry[0], entry[1]
    step = PREFETCHER.take(key)
    steps[key] = [_upload(step, tf), step.level, True]
    _trim(steps, {key})
    return steps[key][0], step.level


def _trim(steps: OrderedDict, keep: set) -> None:
    """Drop the least recently used steps while they hold more than STEP_TEXTURE_BUDGET
    bytes and more than MIN_STEPS_ON_GPU are kept, never those in ``keep``."""
    total = sum(entry[0].volume.data.size * 4 for entry in steps.values())  # float32 textures
    for old in [k for k in steps if k not in keep]:
        if total <= STEP_TEXTURE_BUDGET or len(steps) <= MIN_STEPS_ON_GPU:
            break
        total -= steps[old][0].volume.data.size * 4
        del steps[old]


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
            files, w, field, request, _log_scale = key
            if not files:
                raise VolVizError("no file at this frame (outside the sequence)", element=obj.name)
            if not obj.data.is_sequence:
                resources, level = preview_resources(read_vdb_preview(files[0], field or None), tf, request)
            else:
                STATS.frames += 1
                shown = [_step(obj, (f, field), tf) for f in files]
                resources, level = shown[0]
                if len(shown) == 2:
                    try:
                        resources = resources.blended_with(shown[1][0], w)
                    except ValueError:
                        raise VolVizError(
                            "blending steps needs the same grid at both (turn Interpolate Steps off)",
                            path=files[1],
                            element=obj.name,
                        ) from None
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
    steps = _steps.setdefault(obj.session_uid, OrderedDict())
    if not upcoming or upcoming[0] in steps:
        return False  # one step ahead of those shown is enough: double buffering
    key = upcoming[0]
    step = PREFETCHER.peek(key)
    if step is None:
        return None
    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return False
    steps[key] = [_upload(step, tf), step.level, False]
    files_shown, _w, field = _cache[obj.session_uid][0][:3]
    _trim(steps, {key, *((f, field) for f in files_shown)})
    return True


def _upload_ahead_timer():
    """Main-thread timer while a movie plays: uploads each previewed sequence's next step."""
    pending = False
    for obj in bpy.context.scene.objects:
        if is_previewed(obj):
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


def shown_bricks(obj) -> str | None:
    """What the panel says of a volume the preview draws from its stored bricks (a sparse
    VDB), or None (drawn densely, or not loaded yet)."""
    entry = _cache.get(obj.session_uid)
    if entry is None or entry[1] is None or not entry[1].sparse:
        return None
    volume = entry[1].volume
    return (
        f"Drawn from {len(volume.coords):,} stored bricks ({100 * volume.fill:.2g}% of the box, "
        f"{entry[1].volume_tex_bytes / 2**20:,.0f} MiB)"
    )


def clear() -> None:
    _cache.clear()
    _steps.clear()
    if bpy.app.timers.is_registered(_upload_ahead_timer):
        bpy.app.timers.unregister(_upload_ahead_timer)
