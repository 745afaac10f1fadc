"""Legends as values and in rendered frames: which volume's colour bar a scene shows, the
channels of a microscopy file (volumes marked *Add to Others*, a colour bar each), the scale
bar's world unit, the legends laid out for an image size (``core.legend`` draws them as RGBA
images), composited into frames (the command line's ``render --legend`` and ``preview
--legend``) and into every frame an animation writes while the scene's *In Renders* is on
(``on_render_write``, the ``render_write`` handler the interface registers). Placement and
size are the scene's ``volviz_legend`` settings (``ui.legend_overlay``)."""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from ...core.color_space import srgb_to_linear
from ...core.legend import (
    ColorBarSpec,
    LegendLayout,
    channel_titles,
    composite_placed,
    file_units_per_pixel,
    lay_out,
    scale_bar_unit,
)
from .volume_object import box_corners, is_volviz_volume


def shows_color_bar(obj) -> bool:
    """Whether a colour bar can show this object's TF: a VolViz volume that is not a label map."""
    return is_volviz_volume(obj) and not obj.volviz.is_labels


# -- what to draw ------------------------------------------------------------------------------


def legend_volume(scene, context_object=None):
    """The volume whose TF the bar shows: the chosen one, else the active VolViz volume, else
    the scene's first."""
    chosen = scene.volviz_legend.volume
    if chosen is not None and chosen.name in scene.objects:
        return chosen
    if context_object is not None and shows_color_bar(context_object):
        return context_object
    return next((o for o in scene.objects if shows_color_bar(o)), None)


def title_of(obj, settings) -> str:
    if settings.title:
        return settings.title
    field = obj.volviz.field_name or obj.name
    return f"{field} ({obj.volviz.units})" if obj.volviz.units else field


def _shown(obj, viewport: bool) -> bool:
    return obj.visible_get() if viewport else not obj.hide_render


def channels_of(scene, obj, viewport: bool = False) -> list:
    """[(volume, its colour bar's title)]: ``obj`` and its title, or where ``obj`` is a channel
    of a microscopy file (*Add to Others*), each channel of that file shown (in renders; in
    the viewport with ``viewport``), in the scene's order, titled with its channel's name
    (``channel_titles`` of the objects' names, which the import makes the file's and the
    channel's: ``import_grid._object_name``), after the scene's Title where there is one."""
    settings = scene.volviz_legend
    if not obj.volviz.additive:
        return [(obj, title_of(obj, settings))]
    channels = [
        o for o in scene.objects if shows_color_bar(o) and o.volviz.additive and o.volviz.source == obj.volviz.source
    ]
    titles = dict(zip(channels, channel_titles([o.name for o in channels]), strict=True))
    shown = [o for o in channels if _shown(o, viewport)] or [obj]
    out = []
    for o in shown:
        title = f"{settings.title}: {titles[o]}" if settings.title else titles[o]
        out.append((o, f"{title} ({o.volviz.units})" if o.volviz.units else title))
    return out


def color_bar_of(obj, settings, title: str | None = None):
    """The ``ColorBarSpec`` of ``obj``'s TF, titled ``title`` (default ``title_of``); None
    while its TF is no TF (e.g. Min >= Max while typing)."""
    from ...core.errors import VolVizError
    from ..bridge.tf_settings import transfer_function_of

    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return None
    return ColorBarSpec(tf, title_of(obj, settings) if title is None else title)


def _render_size(scene) -> tuple[int, int]:
    render = scene.render
    return (
        max(1, round(render.resolution_x * render.resolution_percentage / 100)),
        max(1, round(render.resolution_y * render.resolution_percentage / 100)),
    )


def legends_for(
    scene,
    camera,
    context_object=None,
    color_bar: bool | None = None,
    scale: bool | None = None,
    *,
    viewport: bool = False,
    image_size=None,
) -> LegendLayout:
    """The legends to lay over a frame of ``camera`` (a core Camera; None: no scale bar), laid
    out to fit it (``core.legend.lay_out``): the scene's choice of bars, or the ones
    ``color_bar`` and ``scale`` ask for; a colour bar for each shown channel of a microscopy
    file (``channels_of``; ``viewport``: shown in the viewport). ``image_size``: the frame's
    (width, height) (default the camera's, else the scene's render size). Iterating gives
    ((Legend, (x, y)), ...); its ``notes`` say what had no room."""
    settings = scene.volviz_legend
    obj = legend_volume(scene, context_object)
    color_bar = settings.show_color_bar if color_bar is None else color_bar
    scale = settings.show_scale_bar if scale is None else scale
    if image_size is not None:
        size = tuple(image_size)
    else:
        size = _render_size(scene) if camera is None else (camera.width, camera.height)
    bars = []
    if color_bar and obj is not None:
        specs = (color_bar_of(o, settings, title) for o, title in channels_of(scene, obj, viewport))
        bars = [spec for spec in specs if spec is not None]
    units, unit = None, "m"
    if scale and obj is not None and camera is not None:
        # In the file's true lengths: a magnified volume's (micrometres placed as millimetres)
        # scale bar divides its magnification out; in its world unit where that is not metres
        # (particles kept in their file's Mpc, as its VDB states).
        units = file_units_per_pixel(camera, box_corners(obj).mean(axis=0), obj.volviz.magnification)
        unit = scale_bar_unit(_world_unit(obj))
    return lay_out(
        size,
        tuple(bars),
        units,
        settings.corner,
        length=settings.length,
        thickness=settings.thickness,
        font_size=settings.font_size,
        unit=unit,
    )


def _world_unit(obj) -> str:
    """The unit of ``obj``'s world coordinates where they are not metres, as its VDB's grid
    states it (``vdb_read.world_unit_of``), "" for metres."""
    from ..bridge.vdb_read import world_unit_of

    filepath = getattr(obj.data, "filepath", "")
    return world_unit_of(bpy.path.abspath(filepath), obj.volviz.field_name) if filepath else ""


def composite_into(image: np.ndarray, legends) -> np.ndarray:
    """A linear frame with the legends laid over it (a ``LegendLayout``, ``legends_for``'s)."""
    return composite_placed(image, legends)


# -- renders -----------------------------------------------------------------------------------


@bpy.app.handlers.persistent
def on_render_write(scene, *args) -> None:
    """A frame an animation wrote: lay the legends over the file (In Renders on)."""
    if not scene.volviz_legend.in_renders or scene.camera is None:
        return
    from .image_files import read_image, save_image
    from .scene_snapshot import camera_from_blender

    path = Path(bpy.path.abspath(scene.render.frame_path(frame=scene.frame_current)))
    if path.suffix.lower() not in (".png", ".exr") or not path.is_file():
        return
    settings = scene.volviz_legend
    if not (settings.show_color_bar or settings.show_scale_bar):
        return
    image = read_image(path)  # a PNG's values as stored (sRGB), an EXR's linear
    size = (image.shape[1], image.shape[0])  # laid out to fit the frame as written
    if scene.camera.data.type == "PANO":  # no one length a pixel: the colour bar alone
        legends = legends_for(scene, None, scale=False, image_size=size)
    else:
        legends = legends_for(scene, camera_from_blender(scene), image_size=size)
    if legends:
        if path.suffix.lower() == ".png":
            image[..., :3] = srgb_to_linear(image[..., :3])
        save_image(path, composite_into(image, legends))
