"""Scenes as files for the command line and scripts: open a .blend, cut every VolViz volume
with world planes, set the render size, and save a render-ready scene."""

from __future__ import annotations

from pathlib import Path

import bpy

from ...core.errors import VolVizError
from ...core.terminal import captured_output
from .clip_planes import MAX_PLANE_OBJECTS, attach_clip_plane, plane_empty
from .cycles_render import set_volume_mode
from .object_material import refresh_material
from .render_setup import RENDER_PRESETS, cycles_settings, set_up_engine
from .scene_setup import render_ready
from .volume_object import is_volviz_volume


def open_scene(path):
    """Open a .blend file (refused when missing or not a .blend) and return its scene."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    if path.suffix.lower() != ".blend":
        raise VolVizError("a scene is a .blend file (import-grid --blend or the demo write one)", path=path)
    with captured_output():  # Blender's "Read blend" log line
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()))
    return bpy.context.scene


def cut_scene(scene, planes, element: str = "--clip-plane") -> None:
    """An Empty per world plane (nx, ny, nz, d), n.p + d >= 0 kept, cutting every VolViz volume
    of the scene (the preview, Cycles and EEVEE alike, as the UI's clip planes do)."""
    if not planes:
        return
    volumes = [o for o in scene.objects if is_volviz_volume(o)]
    empties = [plane_empty(scene.collection, p, f"{element} {n + 1}") for n, p in enumerate(planes)]
    for obj in volumes:
        for empty in empties:
            if not attach_clip_plane(obj, empty):
                raise VolVizError(f"{obj.name} would have more than {MAX_PLANE_OBJECTS} clip planes", element=element)
        refresh_material(obj)


def set_render_size(scene, resolution: tuple[int, int] | None = None, percentage: int | None = None) -> None:
    """The scene's render size in pixels (width, height) and percentage, where given."""
    if resolution is not None:
        scene.render.resolution_x, scene.render.resolution_y = resolution
    if percentage is not None:
        scene.render.resolution_percentage = percentage


def save_scene(scene, blend, look: str, engine: str, preset: str, corners=None, resolution=None) -> None:
    """Frame the camera (around ``corners``, every VolViz volume by default), apply the look,
    set the render engine and preset up, and save the scene as ``blend``."""
    render_ready(scene, look, corners=corners, resolution=resolution)
    set_up_engine(scene, engine, preset)
    save_as(blend)


def save_as(path, copy: bool = False) -> Path:
    """Save the open scene as ``path`` (``copy``: a copy, the open file stays the current one)."""
    path = Path(path).resolve()
    with captured_output():  # Blender's "Saved as" line
        bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=copy)
    return path


def set_frame_range(scene, first: int, last: int) -> None:
    """The frames Render Animation renders: ``first`` .. ``last``."""
    scene.frame_start, scene.frame_end = first, last


def apply_render_options(
    scene, preset: str | None = None, legend_title: str = "", legend_corner: str = "", overwrite: bool = True
):
    """What ``volviz render`` asks of the scene before it renders: the render preset's size
    and Cycles volume mode (ray-marched or unbiased, which each frame's set-up keeps), the
    legend's title and corner where given, and whether existing frames are rendered again.
    The preset chosen (a RenderPreset) or None."""
    chosen = None
    if preset is not None:
        chosen = RENDER_PRESETS[preset]
        scene.render.resolution_percentage = chosen.percentage
        set_volume_mode(scene, cycles_settings(chosen))
    if legend_title:
        scene.volviz_legend.title = legend_title
    if legend_corner:
        scene.volviz_legend.corner = legend_corner
    if not overwrite:
        scene.render.use_overwrite = False
    return chosen
