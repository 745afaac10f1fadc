"""Legends in the viewport and in renders: the colour bar of a VolViz volume's transfer
function (ticks, field name and units) and a scale bar in world units.

``core.legend`` draws them as RGBA images and lays them out to fit the image
(``core.legend.lay_out``); here they are drawn in the 3D viewport by a ``POST_PIXEL``
handler (one texture per legend, remade only when the TF, the title or the size changes)
and composited into rendered frames (``composite_into``: the command line's ``render
--legend`` and ``preview --legend``, and every frame an animation writes while the scene's
*In Renders* is on, through ``render_write``). Placement and size are the scene's
``volviz_legend`` settings, in the sidebar's Legend panel. The channels of a microscopy
file (volumes marked *Add to Others*) get a colour bar each.
"""

from __future__ import annotations

from pathlib import Path

import bpy
import numpy as np

from ..core.color_space import srgb_to_linear
from ..core.legend import (
    CORNERS,
    REFERENCE_HEIGHT,
    ColorBarSpec,
    LegendLayout,
    channel_titles,
    composite_placed,
    file_units_per_pixel,
    lay_out,
    scale_bar_unit,
)
from .volume_object import box_corners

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
    length: bpy.props.IntProperty(
        name="Length",
        description=f"Bar length in pixels at an image height of {REFERENCE_HEIGHT} (scaled with the height)",
        min=32,
        max=4096,
        default=220,
    )
    thickness: bpy.props.IntProperty(
        name="Width",
        description=f"Bar width in pixels at an image height of {REFERENCE_HEIGHT} (scaled with the height)",
        min=4,
        max=256,
        default=16,
    )
    font_size: bpy.props.IntProperty(
        name="Font Size",
        description=f"Text height in pixels at an image height of {REFERENCE_HEIGHT} (scaled with the height)",
        min=6,
        max=96,
        default=13,
    )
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


def _shown(obj, viewport: bool) -> bool:
    return obj.visible_get() if viewport else not obj.hide_render


def channels_of(scene, obj, viewport: bool = False) -> list:
    """[(volume, its colour bar's title)]: ``obj`` and its title, or where ``obj`` is a channel
    of a microscopy file (*Add to Others*), each channel of that file shown (in renders; in
    the viewport with ``viewport``), in the scene's order, titled with its channel's name
    (``channel_titles`` of the objects' names, which the import makes the file's and the
    channel's: ``grid_import._object_name``), after the scene's Title where there is one."""
    settings = scene.volviz_legend
    if not obj.volviz.additive:
        return [(obj, title_of(obj, settings))]
    channels = [
        o for o in scene.objects if _poll_volume(None, o) and o.volviz.additive and o.volviz.source == obj.volviz.source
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
    from ..core.errors import VolVizError
    from .volume_object import transfer_function_of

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
    states it (``vdb_files.world_unit_of``), "" for metres."""
    from .vdb_files import world_unit_of

    filepath = getattr(obj.data, "filepath", "")
    return world_unit_of(bpy.path.abspath(filepath), obj.volviz.field_name) if filepath else ""


def composite_into(image: np.ndarray, legends) -> np.ndarray:
    """A linear frame with the legends laid over it (a ``LegendLayout``, ``legends_for``'s)."""
    return composite_placed(image, legends)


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


# -- the viewport ------------------------------------------------------------------------------

_textures: dict = {}  # key -> (GPUTexture, width, height)
_handle = None
_viewport_notes: tuple = ()  # what the last viewport layout had no room for (the Legend panel shows it)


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
    global _viewport_notes
    context = bpy.context
    scene, region, rv3d = context.scene, context.region, context.region_data
    if scene is None or rv3d is None or not hasattr(scene, "volviz_legend"):
        return
    settings = scene.volviz_legend
    if not (settings.show_color_bar or settings.show_scale_bar):
        return
    legends = legends_for(scene, _view_camera(region, rv3d), context.active_object, viewport=True)
    _viewport_notes = legends.notes
    for legend, (x, y_top) in legends:
        key = (legend.rgba.shape, legend.ticks, legend.title, float(legend.rgba.sum()))
        texture, w, h = _texture(key, legend)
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
    if settings.show_color_bar or settings.show_scale_bar:
        for note in _viewport_notes:
            col.label(text=f"Viewport: {note}", icon="INFO")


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
