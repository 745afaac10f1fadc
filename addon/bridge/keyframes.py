"""Keyframes over a frame range, which F12's Render Animation and ``volviz render --frames``
follow in every engine: the scene camera's moves (``core.camera_paths``: a turntable, a
flight along a path, a move between two views) and what a volume's look is made of: its
transfer function's range, a blend from one preset to another, its iso value, a clip
plane's position, and the speed a volume movie plays at (slow motion).

Every move is keyed linearly (a camera move on every frame; the look at the range's first
and last frame), so a frame between two keys is their linear blend. A volume's material
follows its keyed settings through the frame handler (``frame_handler``), the VolViz engine
reads them on each frame.
"""

from __future__ import annotations

import math

import numpy as np

from ...core import transfer_function as tfm
from ...core.camera_paths import along_path, between_views, orbit
from ...core.errors import VolVizError
from .object_material import refresh_material
from .scene_setup import volume_corners
from .tf_settings import bulk_edit, fill_points

# Points a preset blend is keyed on (both presets resampled there): a ColorRamp's limit, so
# Cycles and EEVEE evaluate the blend with their own ramps.
BLEND_POINTS = 32


def _interpolate(id_block, kind: str) -> None:
    """Every keyframe of ``id_block``'s action interpolated as ``kind`` (LINEAR, CONSTANT)."""
    from bpy_extras import anim_utils

    animation = id_block.animation_data
    if animation is None or animation.action is None:
        return
    channels = anim_utils.action_get_channelbag_for_slot(animation.action, animation.action_slot)
    for curve in channels.fcurves if channels is not None else ():
        for point in curve.keyframe_points:
            point.interpolation = kind


def _linear(id_block) -> None:
    _interpolate(id_block, "LINEAR")


def _held(id_block) -> None:
    """Each key held until the next: a step shown whole, never a blend of two."""
    _interpolate(id_block, "CONSTANT")


def volumes_centre(scene) -> np.ndarray:
    """The centre of the box around every VolViz volume the scene renders."""
    corners = volume_corners(scene)
    if corners is None:
        raise VolVizError("the scene has no VolViz volume to move the camera about", element="scene")
    return 0.5 * (corners.min(axis=0) + corners.max(axis=0))


def _scene_camera(scene):
    if scene.camera is None:
        raise VolVizError("the scene has no camera to move", element="camera")
    return scene.camera


def key_camera(scene, matrices, first_frame: int) -> None:
    """The scene camera at ``matrices[k]`` (camera-to-world 4x4) on frame ``first_frame + k``:
    location and rotation (quaternion, no Euler flips) keyed on every frame."""
    from mathutils import Matrix

    obj = _scene_camera(scene)
    obj.rotation_mode = "QUATERNION"
    for k, m in enumerate(matrices):
        obj.matrix_world = Matrix(np.asarray(m, dtype=np.float64).tolist())
        obj.keyframe_insert("location", frame=first_frame + k)
        obj.keyframe_insert("rotation_quaternion", frame=first_frame + k)
    _linear(obj)


def _frames(frames: tuple[int, int]) -> tuple[int, int]:
    first, last = (int(f) for f in frames)
    if last < first:
        raise VolVizError(f"a frame range runs forwards, got {first}-{last}", element="frames")
    return first, last


def key_orbit(scene, degrees: float, frames: tuple[int, int], axis=(0.0, 0.0, 1.0)) -> None:
    """A turntable: the scene camera as it is now, turned ``degrees`` about the vertical line
    (``axis``) through the volumes' centre over ``frames`` (first, last), keeping its framing."""
    first, last = _frames(frames)
    start = np.array(_scene_camera(scene).matrix_world)
    key_camera(scene, orbit(start, volumes_centre(scene), degrees, last - first + 1, axis), first)


def key_path(scene, points, frames: tuple[int, int], look_at_centre: bool = False) -> None:
    """A flight along the polyline ``points`` ((N, 3) world) over ``frames``, at constant
    speed, looking ahead (or at the volumes' centre)."""
    first, last = _frames(frames)
    target = volumes_centre(scene) if look_at_centre else None
    key_camera(scene, along_path(points, last - first + 1, target=target), first)


def path_of_curve(obj, samples: int = 256) -> np.ndarray:
    """(N, 3) world points along a Blender curve object (its evaluated mesh's vertices, in
    their order), for ``key_path``."""
    import bpy

    if obj is None or obj.type != "CURVE":
        raise VolVizError("a camera path is a curve object", element=getattr(obj, "name", "path"))
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        local = np.array([v.co[:] for v in mesh.vertices], dtype=np.float64)
    finally:
        evaluated.to_mesh_clear()
    if len(local) < 2:
        raise VolVizError("the curve has fewer than 2 points", element=obj.name)
    m = np.array(obj.matrix_world)
    return local @ m[:3, :3].T + m[:3, 3]


def key_between_views(scene, first_view, last_view, frames: tuple[int, int]) -> None:
    """The camera moved from ``first_view`` to ``last_view`` (camera-to-world 4x4 each) over ``frames``."""
    first, last = _frames(frames)
    key_camera(scene, between_views(first_view, last_view, last - first + 1), first)


def _key_settings(obj, names, first: int, last: int, start: dict, end: dict) -> None:
    settings = obj.volviz
    for frame, values in ((first, start), (last, end)):
        with bulk_edit():
            for name in names:
                setattr(settings, name, values[name])
        for name in names:
            obj.keyframe_insert(data_path=f"volviz.{name}", frame=frame)
    _linear(obj)
    refresh_material(obj)


def key_tf_range(obj, frames: tuple[int, int], start: tuple[float, float], end: tuple[float, float]) -> None:
    """The TF's value range (Min, Max) from ``start`` on the first frame to ``end`` on the last."""
    first, last = _frames(frames)
    for lo, hi in (start, end):
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise VolVizError(f"a TF range needs finite Min < Max, got {lo}, {hi}", element="TF range")
    names = ("value_min", "value_max")
    _key_settings(obj, names, first, last, dict(zip(names, start, strict=True)), dict(zip(names, end, strict=True)))


def key_iso(obj, frames: tuple[int, int], start: float, end: float) -> None:
    """The iso value from ``start`` to ``end``."""
    first, last = _frames(frames)
    _key_settings(obj, ("iso_value",), first, last, {"iso_value": start}, {"iso_value": end})


def blend_points(name: str, count: int = BLEND_POINTS):
    """(colours, relative extinctions) of preset ``name`` at ``count`` evenly spaced u."""
    colors, extinction = tfm.preset_points(name)
    u = np.linspace(0.0, 1.0, count)
    cu = np.array([p for p, _ in colors])
    rgb = np.array([c for _, c in colors], dtype=np.float64)
    eu, ev = np.array([p for p, _ in extinction]), np.array([e for _, e in extinction], dtype=np.float64)
    return (
        [(float(x), tuple(float(np.interp(x, cu, rgb[:, c])) for c in range(3))) for x in u],
        [(float(x), float(np.interp(x, eu, ev))) for x in u],
    )


def key_preset_blend(obj, frames: tuple[int, int], first_preset: str, last_preset: str) -> None:
    """The TF's colours and extinction from preset ``first_preset`` to ``last_preset``: both
    resampled on BLEND_POINTS positions and each point's colour and extinction keyed."""
    first, last = _frames(frames)
    known = tfm.preset_names()
    for name in (first_preset, last_preset):
        if name not in known:
            raise VolVizError(f"unknown preset {name!r} (known: {', '.join(known)})", element="TF preset")
    settings = obj.volviz
    if settings.is_labels:
        raise VolVizError("a label map is coloured per label, not by a preset", element=obj.name)
    for frame, name in ((first, first_preset), (last, last_preset)):
        colors, extinction = blend_points(name)
        with bulk_edit():
            settings.use_bands = False
            fill_points(settings, colors, extinction)
        for n in range(BLEND_POINTS):
            obj.keyframe_insert(data_path=f"volviz.color_points[{n}].color", frame=frame)
            obj.keyframe_insert(data_path=f"volviz.extinction_points[{n}].extinction", frame=frame)
    _linear(obj)
    refresh_material(obj)


def key_clip_plane(plane_obj, frames: tuple[int, int], distance: float) -> None:
    """A clip plane's Empty moved ``distance`` world units along its normal (its local +Z) over
    ``frames``: the cut sweeps through the volume."""
    first, last = _frames(frames)
    start = np.array(plane_obj.matrix_world)
    normal = start[:3, 2] / np.linalg.norm(start[:3, 2])
    for frame, offset in ((first, 0.0), (last, distance)):
        plane_obj.location = tuple(start[:3, 3] + offset * normal)
        plane_obj.keyframe_insert("location", frame=frame)
    _linear(plane_obj)


def key_time_speed(obj, frames: tuple[int, int], speed: float) -> list[int]:
    """A volume movie (a VDB sequence, as ``bake`` makes it) played at ``speed`` time steps a
    frame over ``frames``: 0.5 holds each step two frames (slow motion), 2 skips every other
    one. From the step the first frame shows, frame f shows step floor(s0 + speed (f - first)),
    held at the last step. Blender's own sequence settings carry it (the Volume's frame offset
    keyed on every frame, held), so Render Animation, Cycles, EEVEE and the VolViz engine all
    read the same file. Returns the step (0-based) each frame of the range shows."""
    first, last = _frames(frames)
    data = obj.data
    if obj.type != "VOLUME" or not data.is_sequence:
        raise VolVizError(
            "a time speed plays a volume movie (a VDB sequence); this volume is one file", element=obj.name
        )
    if not (math.isfinite(speed) and speed > 0):
        raise VolVizError(f"the time speed is time steps a frame, above 0; got {speed:g}", element="time speed")
    steps = len(obj.get("volviz_times", ())) or data.frame_duration
    start = min(max(first - data.frame_start, 0), steps - 1)
    shown = [min(int(math.floor(start + speed * (f - first) + 1e-9)), steps - 1) for f in range(first, last + 1)]
    data.frame_duration = max(data.frame_duration, last - data.frame_start + 1)
    for f, step in zip(range(first, last + 1), shown, strict=True):
        data.frame_offset = step - (f - data.frame_start)  # file number k + 1 + offset = step + 1
        data.keyframe_insert("frame_offset", frame=f)
    _held(data)
    return shown
