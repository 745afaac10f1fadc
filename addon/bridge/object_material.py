"""The material of a VolViz volume kept in step with its settings: what it is built from
(field, TF, style, anisotropy, what it cuts) and the refresh that rebuilds it."""

from __future__ import annotations

import numpy as np

from ...core.label_maps import LabelTable
from ...core.transfer_function import TransferFunction
from .clip_planes import clip_plane_objects
from .cycles_material import Clip, update_label_material, update_volume_material
from .sequence_frames import volume_file_at
from .tf_settings import transfer_function_of
from .vdb_read import inside_grid_of


def material_inputs(obj, settings=None) -> tuple | None:
    """What an object's material is built from: (field, TF, style, anisotropy, Clip or
    None), of the object's ``volviz`` settings or of ``settings`` (an evaluated copy's); None
    while they describe no valid TF."""
    from ...core.errors import VolVizError

    settings = settings or obj.volviz
    try:
        tf = transfer_function_of(settings)
        clip = clip_of(obj, settings, tf)
    except VolVizError:
        return None
    return settings.field_name, tf, settings.style, float(settings.anisotropy), clip


def clip_of(obj, settings=None, tf=None) -> Clip | None:
    """What the object's material cuts away (None: nothing), as the preview cuts it: the
    clip box in the box of the grid the frame shows (read from the VDB's metadata), the
    clip plane objects (by name: the material follows them as they move), and the bounds
    of what the preview draws where Cycles and EEVEE would draw beyond them (``Clip``):
    the box drawn where ``tf`` (the TF in use) gives the background 0 an extinction (Cycles
    would draw it around the grid's active voxels), else the data's box of a VDB whose ring of
    face copies holds anything (the same on every step of a series)."""
    from .vdb_read import read_vdb_box

    settings = settings or obj.volviz
    box = lo = hi = bounds = None
    path = volume_file_at(obj)
    if path is not None and path.is_file():  # outside a sequence's frames nothing shows
        boxes = read_vdb_box(path, settings.field_name or None)
        if settings.use_clip_box:
            box = _rows(boxes.drawn)
            lo, hi = tuple(float(v) for v in settings.clip_min), tuple(float(v) for v in settings.clip_max)
        if tf is not None and float(tf.classify(np.zeros(1))[1][0]) > 0:
            bounds = _rows(boxes.drawn)
        elif boxes.ring:
            bounds = _rows(boxes.data)
    names = tuple((plane.original or plane).name for plane in clip_plane_objects(settings))
    if box is None and bounds is None and not names:
        return None
    return Clip(box, lo, hi, names, bounds)


def _rows(matrix) -> tuple:
    return tuple(tuple(float(v) for v in row) for row in matrix)


def refresh_material(obj, inputs: tuple | None = None) -> TransferFunction | None:
    """Rebuild the object's material from its settings (or from ``material_inputs``); the
    TF used, or None when it is invalid."""
    inputs = inputs or material_inputs(obj)
    if inputs is None:
        return None  # e.g. Min >= Max while the user is typing: keep the last good material
    field_name, tf, style, anisotropy, clip = inputs
    if obj.data.materials and obj.data.materials[0] is not None:
        import bpy

        if isinstance(tf, LabelTable):
            update_label_material(obj.data.materials[0], field_name, tf, style, anisotropy, clip)
        else:
            inside = inside_grid_of(bpy.path.abspath(obj.data.filepath), field_name) if obj.data.filepath else None
            update_volume_material(obj.data.materials[0], field_name, tf, style, anisotropy, clip, inside)
    return tf
