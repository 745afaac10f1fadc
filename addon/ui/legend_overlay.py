"""Legends in the viewport: the colour bar of a VolViz volume's transfer function (ticks,
field name and units) and a scale bar in world units, drawn by a ``POST_PIXEL`` handler
(one texture per legend, remade only when the TF, the title or the size changes); the
scene's ``volviz_legend`` settings and the sidebar's Legend panel. What the legends are and
how they go into rendered frames is ``bridge.legends``; this module registers its
``render_write`` handler.
"""

from __future__ import annotations

import bpy
import numpy as np

from ...core.legend import CORNERS, REFERENCE_HEIGHT
from ..bridge.legends import legends_for, on_render_write, shows_color_bar

CORNER_ITEMS = [(c, c.replace("_", " ").title(), f"Place the legend at the {c.replace('_', ' ')}") for c in CORNERS]


def _poll_volume(self, obj) -> bool:
    return shows_color_bar(obj)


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
    from ...core.camera import Camera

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
    if on_render_write not in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.append(on_render_write)


def unregister() -> None:
    global _handle
    if on_render_write in bpy.app.handlers.render_write:
        bpy.app.handlers.render_write.remove(on_render_write)
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
    _textures.clear()
    del bpy.types.Scene.volviz_legend
