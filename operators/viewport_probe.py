"""Probe: the active volume's value (and vector) under the mouse, in the status bar, while the
modal operator runs (Esc or right-click ends it; the view still navigates). The value is
``core.ray_probe``'s: where the view ray through the mouse sees the volume half opaque, else
its largest value along the ray; in the world as the scene places the volume."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import bpy
import numpy as np

from ..addon.bridge.tf_settings import transfer_function_of
from ..addon.bridge.vdb_read import read_vdb, read_vdb_vectors
from ..addon.bridge.volume_object import active_volume
from ..core.errors import VolVizError
from ..core.ray_probe import probe_ray

_placed: dict = {}  # (path, field, mtime, matrix) -> the volume placed in the world


def placed_volume(obj):
    """The object's shown field, placed as the scene places it (cached while unchanged)."""
    path = Path(bpy.path.abspath(obj.data.filepath))
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    key = (str(path), obj.volviz.field_name, path.stat().st_mtime if path.exists() else 0.0, matrix.tobytes())
    if key not in _placed:
        _placed.clear()
        volume = read_vdb(path, obj.volviz.field_name or None)[0]
        vectors = read_vdb_vectors(path, none_ok=True)
        placed = dataclasses.replace(volume, index_to_world=matrix @ volume.index_to_world)
        if vectors and vectors[0].shape == volume.shape:
            placed = dataclasses.replace(placed, vector=vectors[0].data, vector_name=vectors[0].field_name)
        _placed[key] = placed
    return _placed[key]


def status_for_ray(obj, origin, direction) -> str:
    """The status bar's text for a world ray through VolViz volume ``obj``."""
    volume = placed_volume(obj)
    found = probe_ray(volume, transfer_function_of(obj.volviz), origin, direction)
    if found is None:
        return f"{obj.name}: the ray misses the volume"
    return f"{obj.name}: " + found.text(volume.field_name, volume.units)


def _view_under(window, x: int, y: int):
    """(region, region_3d) of the 3D view under window point (x, y), None elsewhere: the
    operator starts from the Properties editor's button and probes whichever view the mouse is in."""
    for area in window.screen.areas:
        if area.type != "VIEW_3D":
            continue
        for region in area.regions:
            if (
                region.type == "WINDOW"
                and region.x <= x < region.x + region.width
                and region.y <= y < region.y + region.height
            ):
                return region, area.spaces.active.region_3d
    return None


class VOLVIZ_OT_probe_viewport(bpy.types.Operator):
    """Show the active volume's value (and vector) under the mouse in the status bar (Esc ends)"""

    bl_idname = "volviz.probe_viewport"
    bl_label = "Probe Under Mouse"

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None and context.window is not None

    def invoke(self, context, event):
        context.window_manager.modal_handler_add(self)
        context.workspace.status_text_set("VolViz probe: move the mouse over the volume (Esc ends)")
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type in {"ESC", "RIGHTMOUSE"}:
            context.workspace.status_text_set(None)
            return {"FINISHED"}
        view = _view_under(context.window, event.mouse_x, event.mouse_y) if event.type == "MOUSEMOVE" else None
        if view is not None:
            from bpy_extras import view3d_utils

            region, region_3d = view
            obj = active_volume(context)
            coord = (event.mouse_x - region.x, event.mouse_y - region.y)
            origin = view3d_utils.region_2d_to_origin_3d(region, region_3d, coord)
            direction = view3d_utils.region_2d_to_vector_3d(region, region_3d, coord)
            try:
                text = status_for_ray(obj, np.array(origin), np.array(direction)) if obj else "no active volume"
            except VolVizError as err:
                text = str(err)
            context.workspace.status_text_set(text)
        return {"PASS_THROUGH"}


classes = (VOLVIZ_OT_probe_viewport,)
