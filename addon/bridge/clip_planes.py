"""Clip plane objects: the Empties that cut a volume (the first plane and More Clip
Planes), an Empty made for a world plane, and an object's local XY plane as a world plane."""

from __future__ import annotations

MAX_PLANE_OBJECTS = 6  # with the clip box's six, the preview's MAX_CLIP_PLANES


def clip_plane_objects(settings) -> list:
    """The objects that cut the volume: the first clip plane (when on) and every enabled one
    of More Clip Planes, in order, at most MAX_PLANE_OBJECTS."""
    objects = [settings.clip_plane] if settings.use_clip_plane and settings.clip_plane is not None else []
    objects += [item.plane for item in settings.more_clip_planes if item.enabled and item.plane is not None]
    return objects[:MAX_PLANE_OBJECTS]


def attach_clip_plane(obj, plane_obj) -> bool:
    """Cut ``obj`` with ``plane_obj`` too: the first clip plane when it is free, else the next
    of More Clip Planes; False when the volume already has MAX_PLANE_OBJECTS."""
    settings = obj.volviz
    if settings.clip_plane is None or not settings.use_clip_plane:
        settings.clip_plane, settings.use_clip_plane = plane_obj, True
        return True
    if len(clip_plane_objects(settings)) >= MAX_PLANE_OBJECTS:
        return False
    item = settings.more_clip_planes.add()
    item.plane, item.enabled = plane_obj, True
    return True


def plane_empty(collection, plane, name: str = "Clip Plane"):
    """An Empty whose local XY plane is the world plane (nx, ny, nz, d) and whose +Z (its
    arrow) points to the side n.p + d > 0: at the plane's point nearest the origin."""
    import bpy
    import numpy as np
    from mathutils import Vector

    n = np.asarray(plane[:3], dtype=np.float64)
    length = float(np.linalg.norm(n))
    empty = bpy.data.objects.new(name, None)
    empty.empty_display_type = "SINGLE_ARROW"
    empty.location = tuple(-float(plane[3]) * n / length**2)
    empty.rotation_mode = "QUATERNION"
    empty.rotation_quaternion = Vector((0.0, 0.0, 1.0)).rotation_difference(Vector(tuple(n / length)))
    collection.objects.link(empty)
    return empty


def clip_planes_of(settings) -> tuple:
    """The world planes (nx, ny, nz, d), n.p + d >= 0 kept, of the clip plane objects: each
    one's local z >= 0, i.e. the third row of its world-to-local matrix (a degenerate,
    zero-scaled object cuts nothing)."""
    planes = (local_xy_plane(plane_obj) for plane_obj in clip_plane_objects(settings))
    return tuple(plane for plane in planes if plane is not None)


def local_xy_plane(plane_obj) -> tuple | None:
    """The world plane (nx, ny, nz, d) of an object's local XY plane, its +Z side where
    n.p + d > 0: the third row of its world-to-local matrix (None for a degenerate one)."""
    import numpy as np

    try:
        row = np.linalg.inv(np.array(plane_obj.matrix_world, dtype=np.float64))[2]
    except np.linalg.LinAlgError:
        return None  # scaled to zero
    return tuple(float(v) for v in row) if np.linalg.norm(row[:3]) > 0 else None
