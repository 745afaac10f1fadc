"""The VolViz panels: the 3D viewport sidebar and the Volume data properties.

Both draw the same layout: field and data, value range with the histogram,
transfer function (preset, points or bands, files), preview and quality.
"""

from __future__ import annotations

import bpy

from ...core.lighting import MAX_LIGHTS
from ...core.quality_presets import PRESETS, preset_cost
from ...reference.mitsuba_render import mitsuba_missing
from ..bridge.preview_cache import shown_bricks, shown_shape
from ..bridge.scene_lights import scene_light_list
from ..bridge.study_record import last_study
from ..bridge.volume_object import active_volume
from . import legend_overlay, tf_editor


def _draw_points(layout, settings, collection: str, value_prop: str) -> None:
    items = getattr(settings, collection)
    for index, item in enumerate(items):
        row = layout.row(align=True)
        row.prop(item, "position", text="")
        row.prop(item, value_prop, text="")
        op = row.operator("volviz.tf_remove", text="", icon="X")
        op.collection, op.index = collection, index
    layout.operator("volviz.tf_add", text="Add Point", icon="ADD").collection = collection


def _draw_quality(layout, obj) -> None:
    """The quality presets, each with its price: measured by the last ``volviz study`` here,
    or estimated from the study in docs/benchmarks.md when there is none."""
    layout.prop(obj.volviz, "quality")
    study = last_study()
    shape = shown_shape(obj)  # None until the preview has loaded it: the study's own volume
    col = layout.column(align=True)
    for preset in PRESETS:
        cost = preset_cost(preset, shape, study)
        if cost is not None:
            col.label(text=f"{preset.label}: {cost.describe()}")
    if study is None:
        col.label(text="Run ./volviz study to measure these here", icon="INFO")


def draw_data(layout, obj) -> None:
    """The field, its data range and histogram, the movie step, the fields on demand."""
    settings = obj.volviz
    col = layout.column()
    col.label(text=f"Field: {settings.field_name}  ({settings.source_dtype or 'float32'})")
    col.label(text=f"Data: {settings.data_min:.4g} .. {settings.data_max:.4g}")
    if settings.histogram:
        col.label(text=settings.histogram)
    if settings.masked_voxels:
        col.label(text=f"{settings.masked_voxels} NaN/Inf voxels masked", icon="ERROR")
    if settings.magnification != 1.0:
        col.label(text=f"Placed {settings.magnification:.4g}x its file's size (for OpenVDB)", icon="INFO")
    if obj.data.is_sequence and "volviz_times" in obj:
        # A volume movie: which step the current frame shows, and its physical time.
        from ...core.time_series import sequence_frame
        from ..bridge.sequence_frames import sequence_stride

        data, times = obj.data, list(obj["volviz_times"])
        frame = bpy.context.scene.frame_current
        number = sequence_frame(frame, data.frame_start, data.frame_duration, data.frame_offset, data.sequence_mode)
        if number is not None and 1 <= number <= len(times):
            col.label(text=f"Step {number} of {len(times)}, t = {times[number - 1]:.6g}", icon="TIME")
        else:
            col.label(text=f"No step at this frame ({len(times)} steps)", icon="TIME")
        if sequence_stride(obj) > 1:  # slow motion: blend the steps on the GPU
            col.prop(obj.volviz, "interpolate_steps")
        from ..bridge.step_prefetch import STATS

        col.label(text=f"Playback: {STATS.describe()}", icon="PLAY")
    if "volviz_particles" in obj:
        # A particle volume: its fields are resampled on demand (only the ones in use).
        row = col.row(align=True)
        row.operator_menu_enum("volviz.resample_particle_field", "field_name", text="Field", icon="PARTICLES")
    if "volviz_mesh" in obj:
        # A mesh volume: its fields are converted on demand (only the ones in use).
        row = col.row(align=True)
        row.operator_menu_enum("volviz.convert_mesh_field", "field_name", text="Field", icon="MESH_DATA")
    col.operator("volviz.plot_over_line", icon="GRAPH")
    col.operator("volviz.probe_viewport", icon="EYEDROPPER")
    vectors = [g.name for g in obj.data.grids if g.data_type == "VECTOR_FLOAT"]
    if vectors:
        col.label(text=f"Vector grids: {', '.join(vectors)}", icon="FORCE_WIND")
        col.operator("volviz.add_streamlines", icon="FORCE_WIND")
        col.operator("volviz.add_glyphs", icon="EMPTY_SINGLE_ARROW")
        col.operator_menu_enum("volviz.add_derived_field", "derived", text="Derived Field", icon="MOD_WAVE")
        if obj.data.is_sequence:
            col.operator("volviz.add_pathlines", icon="PARTICLES")


def draw_labels(layout, settings) -> None:
    """A label map's labels: colour, shown, name, ID."""
    box = layout.column()
    box.prop(settings, "max_extinction")
    box.prop(settings, "style")
    for label in settings.labels:
        row = box.row(align=True)
        row.prop(label, "visible", text="", icon="HIDE_OFF" if label.visible else "HIDE_ON", emboss=False)
        row.prop(label, "color", text="")
        row.prop(label, "name", text="")
        row.label(text=str(label.label_id))


def _draw_histogram(layout, obj) -> None:
    """The data's histogram over Min..Max, as the colour ramp below spans it."""
    from ...core.errors import VolVizError
    from ...core.value_statistics import histogram_line
    from ..bridge.tf_settings import transfer_function_of

    if "volviz_histogram" not in obj or obj.volviz.use_bands:
        return
    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return  # Min >= Max while typing
    line = histogram_line(list(obj["volviz_histogram"]), tuple(obj["volviz_histogram_range"]), tf,
                          log_counts=obj.volviz.histogram_log)  # fmt: skip
    row = layout.row(align=True)
    row.label(text=line or "(no voxels in Min..Max)")
    row.prop(obj.volviz, "histogram_log", text="", icon="GRAPH")
    picture = histogram_picture(obj, tf)
    if picture is not None and picture.preview is not None and picture.preview.icon_id:  # none headless
        layout.template_icon(icon_value=picture.preview.icon_id, scale=6.0)


HISTOGRAM_IMAGE = "VolViz histogram"
_pictured: dict = {}  # the image's key: what it shows


def histogram_picture(obj, tf):
    """The histogram picture (``core.histogram_image``) of ``obj`` under ``tf``, in the image
    datablock HISTOGRAM_IMAGE, redrawn when the data, the TF or the log setting change."""
    from ...core.histogram_image import histogram_image

    counts, extent = list(obj["volviz_histogram"]), tuple(obj["volviz_histogram_range"])
    key = (obj.name, hash(tuple(counts)), extent, repr(tf), bool(obj.volviz.histogram_log))
    image = bpy.data.images.get(HISTOGRAM_IMAGE)
    if image is not None and _pictured.get("key") == key:
        return image
    pixels = histogram_image(counts, extent, tf, log_counts=obj.volviz.histogram_log)
    height, width = pixels.shape[:2]
    if image is None or tuple(image.size) != (width, height):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(HISTOGRAM_IMAGE, width, height, alpha=True, float_buffer=True)
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    image.preview_ensure()
    _pictured["key"] = key
    return image


def draw_transfer_function(layout, obj) -> None:
    """Range, preset, extinction, style, bands or points, files."""
    settings = obj.volviz
    if settings.is_labels:
        draw_labels(layout, settings)
        return
    box = layout.column()
    row = box.row(align=True)
    row.prop(settings, "value_min")
    row.prop(settings, "value_max")
    row = box.row(align=True)
    row.prop(settings, "log_scale")
    row.operator("volviz.tf_fit_range", text="Fit", icon="FULLSCREEN_ENTER")
    row = box.row(align=True)
    row.prop(settings, "preset")
    row.prop(settings, "preset_reversed", text="", icon="ARROW_LEFTRIGHT")
    box.prop(settings, "max_extinction")
    box.prop(settings, "style")
    _draw_histogram(box, obj)
    if settings.style == "scattering":
        box.prop(settings, "anisotropy")
        box.prop(settings, "multiple_scattering")
    box.prop(settings, "use_bands")
    if settings.use_bands:
        for index, band in enumerate(settings.bands):
            sub = box.box()
            row = sub.row(align=True)
            row.prop(band, "centre")
            row.prop(band, "width")
            op = row.operator("volviz.tf_remove", text="", icon="X")
            op.collection, op.index = "bands", index
            row = sub.row(align=True)
            row.prop(band, "hue_shift")
            row.prop(band, "hue_scale")
            sub.prop(band, "opacity")
        box.operator("volviz.tf_add", text="Add Band", icon="ADD").collection = "bands"
    else:
        tf_editor.draw(box, obj)
        box.prop(settings, "show_points")
        if settings.show_points:
            box.label(text="Colour points")
            _draw_points(box, settings, "color_points", "color")
            box.label(text="Extinction points (relative)")
            _draw_points(box, settings, "extinction_points", "extinction")
    row = box.row(align=True)
    row.operator("volviz.tf_load", icon="FILE_FOLDER")
    row.operator("volviz.tf_save", icon="FILE_TICK")


def _draw_lighting(box, settings) -> None:
    """The composite's lighting: shading coefficients, or the lit preview's lights."""
    box.prop(settings, "lighting")
    if settings.lighting == "shaded":
        row = box.row(align=True)
        row.prop(settings, "gradient_method", text="")
        row.prop(settings, "shade_light", text="")
        box.prop(settings, "gradient_modulation")
        row = box.row(align=True)
        for name in ("shade_ambient", "shade_diffuse", "shade_specular", "shade_shininess"):
            row.prop(settings, name)
    elif settings.lighting == "lit":
        found = len(scene_light_list(bpy.context.scene))
        box.prop(settings, "shadow_resolution")
        box.prop(settings, "anisotropy")
        shadowed = min(found, MAX_LIGHTS)
        note = f"{shadowed} sun/point light{'s' if shadowed != 1 else ''} shadowed, the world as ambient light"
        if found > MAX_LIGHTS:
            note += f" ({found - MAX_LIGHTS} more not drawn)"
        box.label(text=note, icon="LIGHT_SUN")


def draw_preview(layout, obj) -> None:
    """The GPU preview: mode, quality, clipping, slices."""
    settings = obj.volviz
    box = layout.column()
    row = box.row()
    row.prop(settings, "show_preview")
    row.prop(settings, "additive")
    box.prop(settings, "preview_mode")
    if settings.preview_mode in ("iso", "dvt"):
        box.prop(settings, "iso_value")
    if settings.preview_mode == "iso":
        row = box.row(align=True)
        row.prop(settings, "shading")
        row.prop(settings, "iso_opacity")
        for index, item in enumerate(settings.more_isosurfaces):
            row = box.row(align=True)
            row.prop(item, "enabled", text="")
            row.prop(item, "value")
            row.prop(item, "color", text="")
            row.prop(item, "opacity")
            row.operator("volviz.remove_isosurface", text="", icon="X").index = index
        box.operator("volviz.add_isosurface", icon="ADD")
    if settings.preview_mode == "composite":
        _draw_quality(box, obj)
        box.prop(settings, "classification")
        if not settings.is_labels:
            _draw_lighting(box, settings)
    row = box.row(align=True)
    row.prop(settings, "samples_per_voxel")
    row.prop(settings, "interactive_samples_per_voxel")
    row = box.row(align=True)
    row.prop(settings, "jitter")
    row.prop(settings, "use_scene_depth")
    box.prop(settings, "use_clip_box")
    if settings.use_clip_box:
        row = box.row()
        row.column().prop(settings, "clip_min")
        row.column().prop(settings, "clip_max")
    row = box.row(align=True)
    row.prop(settings, "use_clip_plane")
    row.prop(settings, "clip_plane", text="")
    row.operator("volviz.add_clip_plane", text="", icon="ADD")
    for index, item in enumerate(settings.more_clip_planes):
        row = box.row(align=True)
        row.prop(item, "enabled", text=f"Clip Plane {index + 2}")
        row.prop(item, "plane", text="")
        row.operator("volviz.remove_clip_plane", text="", icon="X").index = index
    box.prop(settings, "slices")
    if settings.slices == "orthogonal":
        box.prop(settings, "slice_point")
    elif settings.slices == "multi":
        row = box.row(align=True)
        row.prop(settings, "slice_axis", expand=True)
        row.prop(settings, "slice_count")
    elif settings.slices == "plane":
        row = box.row(align=True)
        row.prop(settings, "slice_plane", text="")
        row.operator("volviz.add_slice_plane", text="", icon="ADD")
    if settings.slices != "none":
        box.prop(settings, "slice_opacity")
    box.prop(settings, "texture_precision")
    if settings.preview_level:
        box.label(
            text=f"Shown at level {settings.preview_level} (1/{2**settings.preview_level} resolution)", icon="INFO"
        )
    bricks = shown_bricks(obj)
    if bricks:
        box.label(text=bricks, icon="INFO")


ENGINE_LOOKS = {
    "VOLVIZ": "F12 draws the preview itself: this mode, clip box and slices",
    "CYCLES": "F12 renders the {style} style, clip box and plane included",
    "BLENDER_EEVEE": "F12 renders the {style} style, clip box and plane included",
}
PREVIEW_ONLY_MODES = {"mip": "MIP", "minip": "MinIP", "average": "Average", "iso": "Isosurface", "dvt": "Distance"}


def draw_render(layout, obj) -> None:
    """What F12 shows with the scene's engine; preview frames and the reference check."""
    settings = obj.volviz
    scene = bpy.context.scene
    box = layout.column()
    box.prop(scene.render, "engine", text="F12")
    look = ENGINE_LOOKS.get(scene.render.engine)
    if look is not None:
        box.label(text=look.format(style=settings.style), icon="INFO")
    mode = PREVIEW_ONLY_MODES.get(settings.preview_mode)
    if mode is not None and scene.render.engine != "VOLVIZ":
        if settings.preview_mode == "iso":
            box.label(text="The isosurface renders here as a mesh:", icon="INFO")
            box.operator("volviz.isosurface_mesh", icon="MESH_ICOSPHERE")
        else:
            box.label(text=f"{mode} renders with the VolViz engine only", icon="ERROR")
    if settings.slices != "none" and scene.render.engine != "VOLVIZ":
        box.label(text="The slices render here as planes:", icon="INFO")
        box.operator("volviz.slice_meshes", icon="MESH_PLANE")
    box.operator("volviz.render_preview", icon="RENDER_STILL")
    missing = mitsuba_missing()
    if missing is None:
        layout.operator("volviz.reference_check", icon="CHECKMARK")
    else:
        layout.label(text=f"Check Against Mitsuba: {missing}", icon="INFO")


SECTIONS = (
    ("Transfer Function", "COLOR", draw_transfer_function),
    ("Preview", "SHADING_RENDERED", draw_preview),
    ("Render", "RENDER_STILL", draw_render),
)


def draw_volume_settings(layout, obj) -> None:
    """Every section in one layout, each in a box (the data properties' panel)."""
    draw_data(layout, obj)
    for label, icon, draw in SECTIONS:
        box = layout.box()
        box.label(text=label, icon=icon)
        draw(box, obj)


class VOLVIZ_PT_volume(bpy.types.Panel):
    """VolViz in the 3D viewport's sidebar"""

    bl_label = "VolViz"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "VolViz"

    def draw(self, context):
        self.layout.menu("VOLVIZ_MT_import", text="Import", icon="IMPORT")
        obj = active_volume(context)
        if obj is None:
            self.layout.label(text="Select a VolViz volume")
            return
        draw_data(self.layout, obj)


def _subpanel(label: str, icon: str, draw) -> type:
    """A sidebar subpanel of VOLVIZ_PT_volume drawing one section for the active volume."""

    def draw_panel(self, context):
        draw(self.layout, active_volume(context))

    def draw_header(self, context):
        self.layout.label(icon=icon)

    key = label.lower().replace(" ", "_")
    return type(
        f"VOLVIZ_PT_volume_{key}",
        (bpy.types.Panel,),
        {
            "__doc__": f"VolViz: {label}",
            "bl_label": label,
            "bl_space_type": "VIEW_3D",
            "bl_region_type": "UI",
            "bl_category": "VolViz",
            "bl_parent_id": "VOLVIZ_PT_volume",
            "poll": classmethod(lambda cls, context: active_volume(context) is not None),
            "draw": draw_panel,
            "draw_header": draw_header,
        },
    )


class VOLVIZ_PT_volume_data(bpy.types.Panel):
    """VolViz in the Volume object's data properties"""

    bl_label = "VolViz"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None

    def draw(self, context):
        draw_volume_settings(self.layout, active_volume(context))


class VOLVIZ_PT_legend(bpy.types.Panel):
    """VolViz: the colour bar and the scale bar, in the viewport and in renders"""

    bl_label = "Legend"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "VolViz"
    bl_parent_id = "VOLVIZ_PT_volume"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.label(icon="COLOR")

    def draw(self, context):
        legend_overlay.draw_panel(self.layout, context.scene)


classes = (
    VOLVIZ_PT_volume,
    *(_subpanel(*section) for section in SECTIONS),
    VOLVIZ_PT_legend,
    VOLVIZ_PT_volume_data,
)
