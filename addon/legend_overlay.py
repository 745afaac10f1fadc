"""Legends in the viewport and in renders: the colour bar of a VolViz volume's transfer
function (ticks, field name and units) and a scale bar in world units.

``core.legend`` draws them as RGBA images; here they are drawn in the 3D viewport by a
``POST_PIXEL`` handler (one texture per legend, remade only when the TF, the title or
the size changes) and composited into rendered frames (``composite_into``: the command
line's ``render --legend`` and ``preview --legend``, and every frame an animation
writes while the scene's *In Renders* is on, through ``render_write``). Placement and
size are the scene's ``volviz_legend`` settings, in the sidebar's Legend panel.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import bpy
import numpy as np

from ..core.color_space import srgb_to_linear
from ..core.legend import (
    CORNERS,
    OPPOSITE_CORNER,
    color_bar,
    composite_linear,
    placement,
    scale_bar,
    view_depth,
    world_per_pixel,
)

CORNER_ITEMS = [(c, c.replace("_", " ").title(), f"Place the legend at the {c.replace('_', ' ')}") for c in CORNERS]


def _poll_volume(self, obj) -> bool:
    return obj.type == "VOLUME" and obj.volviz.is_volume and not obj.volviz.is_labels


class VolVizLegendSettings(bpy.types.PropertyGroup):
    show_color_bar: bpy.props.BoolProperty(
        name="Colour Bar", description="Show the transfer function's colour bar in the viewport", default=False
    )
    show_scale_bar: bpy.props.BoolProperty(
        name="Scale Bar", description="Show a bar of a round world length (at the volume's distance)", default=False
    )
    volume: bpy.props.PointerProperty(
        name="Volume",
        description="Whose transfer function the bar shows (empty: the active VolViz volume)",
        type=bpy.types.Object,
        poll=_poll_volume,
    )
    title: bpy.props.StringProperty(
        name="Title", description="Text above the bar (empty: the field's name and units)", default=""
    )
    corner: bpy.props.EnumProperty(name="Corner", items=CORNER_ITEMS, default="top_right")
    length: bpy.props.IntProperty(name="Length", description="Bar length in pixels", min=32, max=4096, default=220)
    thickness: bpy.props.IntProperty(name="Width", description="Bar width in pixels", min=4, max=256, default=16)
    font_size: bpy.props.IntProperty(name="Font Size", description="Text height in pixels", min=6, max=96, default=13)
    in_renders: bpy.props.BoolProperty(
        name="In Renders",
        description="Composite the legends into the frames renders write (animations, volviz render)",
        default=False,
    )


# -- what to draw ------------------------------------------------------------------------------


def legend_volume(scene, context_object=None):
    """The volume whose TF the bar shows: the chosen one, else the active VolViz volume, else
    the scene's first."""
    chosen = scene.volviz_legend.volume
    if chosen is not None and chosen.name in scene.objects:
        return chosen
    if context_object is not None and _poll_volume(None, context_object):
        return context_object
    return next((o for o in scene.objects if _poll_volume(None, o)), None)


def title_of(obj, settings) -> str:
    if settings.title:
        return settings.title
    field = obj.volviz.field_name or obj.name
    return f"{field} ({obj.volviz.units})" if obj.volviz.units else field


def color_bar_of(obj, settings):
    from ..core.errors import VolVizError
    from .volume_object import transfer_function_of

    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return None  # e.g. Min >= Max while typing
    return _color_bar(tf, title_of(obj, settings), settings.length, settings.thickness, settings.font_size)


# The viewport redraws often with nothing changed: each legend image is drawn (with Pillow)
# once for its inputs (the TF is a frozen, hashable dataclass), not at every redraw.
_color_bar = lru_cache(maxsize=16)(color_bar)
_scale_bar = lru_cache(maxsize=16)(scale_bar)


def _depth(camera_to_world: np.ndarray, obj) -> float:
    centre = np.array(obj.matrix_world) @ np.append(np.mean([tuple(c) for c in obj.bound_box], axis=0), 1.0)
    return view_depth(camera_to_world, centre[:3])


def legends_for(scene, camera, context_object=None, color_bar: bool | None = None, scale: bool | None = None) -> list:
    """[(Legend, corner)] to lay over a frame of ``camera`` (a core Camera): the scene's
    choice of bars, or the ones ``color_bar`` and ``scale`` ask for."""
    settings = scene.volviz_legend
    obj = legend_volume(scene, context_object)
    color_bar = settings.show_color_bar if color_bar is None else color_bar
    scale = settings.show_scale_bar if scale is None else scale
    out = []
    if color_bar and obj is not None:
        bar = color_bar_of(obj, settings)
        if bar is not None:
            out.append((bar, settings.corner))
    if scale and obj is not None:
        # In the file's true lengths: a magnified volume's (micrometres placed as millimetres)
        # scale bar divides its magnification out.
        units = world_per_pixel(camera, _depth(np.asarray(camera.camera_to_world), obj)) / obj.volviz.magnification
        out.append((_scale_bar(units, "m", font_size=settings.font_size), OPPOSITE_CORNER[settings.corner]))
    return out


def composite_into(image: np.ndarray, legends) -> np.ndarray:
    """A linear frame with the legends laid over it."""
    for legend, corner in legends:
        image = composite_linear(image, legend, corner)
    return image


# -- renders -----------------------------------------------------------------------------------


@bpy.app.handlers.persistent
def _on_render_write(scene, *args) -> None:
    """A frame an animation wrote: lay the legends over the file (In Renders on)."""
    if not scene.volviz_legend.in_renders or scene.camera is None:
        return
    from .image_files import read_image, save_image
    from .scene_snapshot import camera_from_blender

    path = Path(bpy.path.abspath(scene.render.frame_path(frame=scene.frame_current)))
    if path.suffix.lower() not in (".png", ".exr") or not path.is_file():
        return
    if scene.camera.data.type == "PANO":  # no one length a pixel: the colour bar alone
        legends = legends_for(scene, None, scale=False)
    else:
        legends = legends_for(scene, camera_from_blender(scene))
    if legends:
        image = read_image(path)  # a PNG's values as stored (sRGB), an EXR's linear
        if path.suffix.lower() == ".png":
            image[..., :3] = srgb_to_linear(image[..., :3])
        save_image(path, composite_into(image, legends))


# -- the viewport ------------------------------------------------------------------------------

_textures: dict = {}  # key -> (GPUTexture, width, height)
_handle = None


def _texture(key, legend):
    import gpu

    if key not in _textures:
        if len(_textures) > 16:
            _textures.clear()
        h, w = legend.rgba.shape[:2]
        flat = np.ascontiguousarray(legend.rgba[::-1], dtype=np.float32).ravel()  # GPU rows bottom-up
        buffer = gpu.types.Buffer("FLOAT", len(flat), flat)
        _textures[key] = (gpu.types.GPUTexture((w, h), format="RGBA32F", data=buffer), w, h)
    return _textures[key]


def _draw_image(texture, x: float, y: float, w: int, h: int) -> None:
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = gpu.shader.from_builtin("IMAGE")
    quad = ((x, y), (x + w, y), (x, y + h), (x + w, y + h))
    batch = batch_for_shader(shader, "TRI_STRIP", {"pos": quad, "texCoord": ((0, 0), (1, 0), (0, 1), (1, 1))})
    gpu.state.blend_set("ALPHA")
    shader.bind()
    shader.uniform_sampler("image", texture)
    batch.draw(shader)
    gpu.state.blend_set("NONE")


def _view_camera(region, rv3d):
    from ..core.camera import Camera

    return Camera(
        np.array(rv3d.view_matrix.inverted()), np.array(rv3d.window_matrix), max(region.width, 1), region.height
    )


def draw_legends() -> None:
    context = bpy.context
    scene, region, rv3d = context.scene, context.region, context.region_data
    if scene is None or rv3d is None or not hasattr(scene, "volviz_legend"):
        return
    settings = scene.volviz_legend
    if not (settings.show_color_bar or settings.show_scale_bar):
        return
    for legend, corner in legends_for(scene, _view_camera(region, rv3d), context.active_object):
        key = (legend.rgba.shape, legend.ticks, float(legend.rgba.sum()))
        texture, w, h = _texture(key, legend)
        x, y_top = placement((region.width, region.height), (w, h), corner)
        _draw_image(texture, x, region.height - y_top - h, w, h)  # region y runs upwards


def draw_panel(layout, scene) -> None:
    settings = scene.volviz_legend
    row = layout.row(align=True)
    row.prop(settings, "show_color_bar", toggle=True)
    row.prop(settings, "show_scale_bar", toggle=True)
    col = layout.column()
    col.prop(settings, "volume")
    col.prop(settings, "title")
    col.prop(settings, "corner")
    row = col.row(align=True)
    row.prop(settings, "length")
    row.prop(settings, "thickness")
    col.prop(settings, "font_size")
    col.prop(settings, "in_renders")


classes = (VolVizLegendSettings,)


def register() -> None:
    global _handle
    bpy.types.Scene.volviz_legend = bpy.props.PointerProperty(type=VolVizLegendSettings)
    _handle = bpy.types.SpaceView3D.draw_handler_add(draw_legends, (), "WINDOW", "POST_PIXEL")
    if _on_render_write not in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.append(_on_render_write)


def unregister() -> None:
    global _handle
    if _on_render_write in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.remove(_on_render_write)
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _textures.clear()
    del bpy.types.Scene.volviz_legend
