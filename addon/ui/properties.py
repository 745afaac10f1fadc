"""Per-object VolViz settings (``bpy.types.Object.volviz``).

The transfer function lives here and only here: colour points, relative
extinction points (times Max Extinction), or feature bands. Every edit
rebuilds the Cycles material and the preview's LUT from the one core
TransferFunction that ``addon.bridge.tf_settings.transfer_function_of`` derives.
"""

from __future__ import annotations

import bpy

from ...core import defaults
from ...core.quality_presets import PRESET_BY_NAME, PRESETS, matching_preset
from ...core.transfer_function import PRESET_LABELS, REVERSED
from ..bridge import isosurface_mesh, slice_meshes, tf_settings
from ..bridge.volume_object import is_volviz_volume
from . import tf_editor

QUALITY_ITEMS = [
    (
        p.name,
        p.label,
        f"{p.samples_per_voxel:g} samples per voxel, {p.classification}-classified"
        f"{', jitter' if p.jitter else ''}; {p.render_samples} Cycles samples",
    )
    for p in PRESETS
]
QUALITY_ITEMS.append(("custom", "Custom", "Settings of your own"))
QUALITY_NAMES = [item[0] for item in QUALITY_ITEMS]


def _tf_changed(self, context):
    if tf_settings.in_bulk_edit():
        return  # a preset or a file is filling the points; one refresh follows
    obj = self.id_data
    if is_volviz_volume(obj):
        tf_editor.after_edit(obj)  # the ramp and curve, material, isosurface colour, slice planes


def _slices_changed(self, context):
    obj = self.id_data
    if is_volviz_volume(obj):
        slice_meshes.sync(obj)


def _iso_changed(self, context):
    obj = self.id_data
    if is_volviz_volume(obj):
        isosurface_mesh.sync(obj)


def _get_quality(self) -> int:
    return QUALITY_NAMES.index(matching_preset(self.samples_per_voxel, self.classification, self.jitter))


def _set_quality(self, index: int) -> None:
    name = QUALITY_NAMES[index]
    if name == "custom":
        return
    preset = PRESET_BY_NAME[name]
    self.samples_per_voxel = preset.samples_per_voxel
    self.classification = preset.classification
    self.jitter = preset.jitter
    self.shadow_resolution = preset.shadow_resolution
    scene = bpy.context.scene
    if scene is not None and hasattr(scene, "cycles"):
        scene.cycles.samples = preset.render_samples


def _preset_chosen(self, context):
    if self.preset == "custom":
        return
    with tf_settings.bulk_edit():
        tf_settings.apply_preset(self, self.preset + (REVERSED if self.preset_reversed else ""))
    _tf_changed(self, context)


class VolVizColorPoint(bpy.types.PropertyGroup):
    position: bpy.props.FloatProperty(
        name="Position", description="Normalised value (0 = Min, 1 = Max)", min=0.0, max=1.0, update=_tf_changed
    )
    color: bpy.props.FloatVectorProperty(
        name="Colour",
        description="Colour (emission) or albedo (scattering)",
        subtype="COLOR",
        size=3,
        min=0.0,
        soft_max=1.0,
        default=(1.0, 1.0, 1.0),
        update=_tf_changed,
    )


class VolVizExtinctionPoint(bpy.types.PropertyGroup):
    position: bpy.props.FloatProperty(
        name="Position", description="Normalised value (0 = Min, 1 = Max)", min=0.0, max=1.0, update=_tf_changed
    )
    extinction: bpy.props.FloatProperty(
        name="Extinction",
        description="Extinction relative to Max Extinction",
        min=0.0,
        max=1.0,
        subtype="FACTOR",
        update=_tf_changed,
    )


class VolVizBand(bpy.types.PropertyGroup):
    centre: bpy.props.FloatProperty(
        name="Centre", description="Band centre in normalised value", min=0.0, max=1.0, default=0.5, update=_tf_changed
    )
    width: bpy.props.FloatProperty(
        name="Width", description="Band width in normalised value", min=1e-4, max=1.0, default=0.1, update=_tf_changed
    )
    hue_scale: bpy.props.FloatProperty(
        name="Hue Scale",
        description="Hue range swept across the band",
        soft_min=-1.0,
        soft_max=1.0,
        default=0.3,
        update=_tf_changed,
    )
    hue_shift: bpy.props.FloatProperty(
        name="Hue Shift",
        description="Hue at the band's start (0..1)",
        min=0.0,
        max=1.0,
        default=0.0,
        update=_tf_changed,
    )
    opacity: bpy.props.FloatProperty(
        name="Opacity",
        description="Extinction inside the band, relative to Max",
        min=0.0,
        max=1.0,
        default=1.0,
        subtype="FACTOR",
        update=_tf_changed,
    )


class VolVizLabel(bpy.types.PropertyGroup):
    """One label of a label map: its ID in the data, a name, a colour, shown or hidden."""

    label_id: bpy.props.IntProperty(name="ID", description="The label's value in the data", min=1)
    name: bpy.props.StringProperty(name="Name", description="What the label is")
    color: bpy.props.FloatVectorProperty(
        name="Colour", subtype="COLOR", size=3, min=0.0, soft_max=1.0, default=(1.0, 1.0, 1.0), update=_tf_changed
    )
    visible: bpy.props.BoolProperty(
        name="Shown", description="Show this label (hidden: transparent)", default=True, update=_tf_changed
    )


class VolVizClipPlane(bpy.types.PropertyGroup):
    """One more clip plane: an object whose local XY plane cuts the volume, +Z kept."""

    enabled: bpy.props.BoolProperty(name="Cut", description="Cut with this plane", default=True, update=_tf_changed)
    plane: bpy.props.PointerProperty(
        name="Plane Object",
        description="The object whose local XY plane cuts the volume (an Empty, say)",
        type=bpy.types.Object,
        poll=lambda self, obj: obj.type != "VOLUME",
        update=_tf_changed,
    )


class VolVizIsosurface(bpy.types.PropertyGroup):
    """One more isosurface drawn with the threshold's in iso mode (its mesh, once made, follows)."""

    enabled: bpy.props.BoolProperty(name="Shown", description="Draw this surface", default=True, update=_iso_changed)
    value: bpy.props.FloatProperty(
        name="Threshold", description="Field value of this surface", default=0.5, update=_iso_changed
    )
    color: bpy.props.FloatVectorProperty(
        name="Colour", subtype="COLOR", size=3, min=0.0, soft_max=1.0, default=(1.0, 1.0, 1.0), update=_iso_changed
    )
    opacity: bpy.props.FloatProperty(
        name="Opacity",
        description="How much of what lies behind it the surface hides",
        min=0.0,
        max=1.0,
        default=1.0,
        update=_iso_changed,
    )


PRESET_ITEMS = [(key, label, f"{label} transfer function") for key, label in PRESET_LABELS.items()]
PRESET_ITEMS.append(("custom", "Custom", "Edited points or a loaded file"))


class VolVizObjectSettings(bpy.types.PropertyGroup):
    is_volume: bpy.props.BoolProperty(
        name="VolViz Volume", description="This object is a volume managed by VolViz", default=False
    )
    field_name: bpy.props.StringProperty(name="Field", description="Name of the grid that the transfer function reads")
    source: bpy.props.StringProperty(
        name="Source", description="The file this volume was imported from", subtype="FILE_PATH"
    )
    source_dtype: bpy.props.StringProperty(name="Data Type", description="Value type in the source file")
    units: bpy.props.StringProperty(
        name="Units", description="The field's unit (from the file; free text), shown in the colour bar"
    )
    magnification: bpy.props.FloatProperty(
        name="Magnification",
        description="How many times larger than its file states the volume is placed (voxels under 0.1 mm are "
        "magnified by a power of ten, as OpenVDB needs); the scale bar shows the file's true lengths",
        default=1.0,
        min=1e-12,
    )
    masked_voxels: bpy.props.IntProperty(name="Masked Voxels", description="NaN/Inf voxels masked on import", min=0)
    histogram: bpy.props.StringProperty(name="Histogram", description="Value histogram (log counts), for display")
    histogram_log: bpy.props.BoolProperty(
        name="Log Counts", description="The histogram above the colour ramp in log counts (off: linear)", default=True
    )
    data_min: bpy.props.FloatProperty(name="Data Min", description="Smallest value in the data")
    data_max: bpy.props.FloatProperty(name="Data Max", description="Largest value in the data")
    preset: bpy.props.EnumProperty(
        name="Preset",
        description="Fill the transfer function from a preset",
        items=PRESET_ITEMS,
        default=defaults.PRESET,
        update=_preset_chosen,
    )
    preset_reversed: bpy.props.BoolProperty(
        name="Reversed",
        description="The preset's colours in reverse order (its extinction kept)",
        default=False,
        update=_preset_chosen,
    )
    style: bpy.props.EnumProperty(
        name="Style",
        description="What the colour means in final renders",
        items=[
            ("scattering", "Scattering", "Colour is the single-scattering albedo, lit by the scene"),
            ("emission", "Emission", "Colour is emitted (emission-absorption, like the preview)"),
        ],
        default=defaults.STYLE,
        update=_tf_changed,
    )
    multiple_scattering: bpy.props.BoolProperty(
        name="Multiple Scattering",
        description="Follow light through many scattering events (off: single scattering)",
        default=False,
    )
    anisotropy: bpy.props.FloatProperty(
        name="Anisotropy",
        description="Henyey-Greenstein g of the scattering (0 isotropic, > 0 forward)",
        min=-0.99,
        max=0.99,
        default=0.0,
        update=_tf_changed,
    )
    value_min: bpy.props.FloatProperty(
        name="Min", description="Field value mapped to the start of the TF", update=_tf_changed
    )
    value_max: bpy.props.FloatProperty(
        name="Max", description="Field value mapped to the end of the TF", default=1.0, update=_tf_changed
    )
    log_scale: bpy.props.BoolProperty(
        name="Log Scale", description="Map log10 of the value (Min must be > 0)", default=False, update=_tf_changed
    )
    max_extinction: bpy.props.FloatProperty(
        name="Max Extinction",
        description="Extinction coefficient of relative extinction 1, per metre",
        min=0.0,
        soft_max=1000.0,
        default=10.0,
        update=_tf_changed,
    )
    is_labels: bpy.props.BoolProperty(
        name="Label Map",
        description="Integer IDs, shown nearest-sampled with a colour per label (set on import)",
        default=False,
    )
    labels: bpy.props.CollectionProperty(type=VolVizLabel)
    tf_editor: bpy.props.PointerProperty(
        name="Transfer Function Editor",
        description="The hidden node group whose ColorRamp and curve edit this volume's TF",
        type=bpy.types.NodeTree,
    )
    show_points: bpy.props.BoolProperty(
        name="Points as Numbers", description="Show the colour and extinction points as rows to type in", default=False
    )
    tf_editor_state: bpy.props.StringProperty(
        name="Editor State", description="What the TF editor last showed (to tell who changed)", options={"HIDDEN"}
    )
    color_points: bpy.props.CollectionProperty(type=VolVizColorPoint)
    extinction_points: bpy.props.CollectionProperty(type=VolVizExtinctionPoint)
    use_bands: bpy.props.BoolProperty(
        name="Feature Bands", description="Build the TF from feature bands instead", default=False, update=_tf_changed
    )
    bands: bpy.props.CollectionProperty(type=VolVizBand)
    preview_mode: bpy.props.EnumProperty(
        name="Mode",
        description="How the preview turns each ray into a colour",
        items=[
            ("composite", "Emission-Absorption", "Front-to-back compositing through the TF"),
            ("mip", "Maximum Intensity", "The largest value along the ray"),
            ("minip", "Minimum Intensity", "The smallest value along the ray"),
            ("average", "Average (X-ray)", "The mean value along the ray"),
            ("iso", "Isosurface", "First hit above the threshold, shaded"),
            ("dvt", "Distance to Value", "Distance from the volume's face to the first hit"),
        ],
    )
    iso_value: bpy.props.FloatProperty(
        name="Threshold",
        description="Field value of the isosurface (its mesh, when made, follows)",
        default=0.5,
        update=_iso_changed,
    )
    shading: bpy.props.BoolProperty(name="Shading", description="Phong-shade the isosurface", default=True)
    iso_opacity: bpy.props.FloatProperty(
        name="Opacity",
        description="How much of what lies behind it the threshold's surface hides (below 1: see the others "
        "through it)",
        min=0.0,
        max=1.0,
        default=1.0,
        update=_iso_changed,
    )
    more_isosurfaces: bpy.props.CollectionProperty(
        type=VolVizIsosurface, name="More Isosurfaces", description="Surfaces drawn with the threshold's (iso mode)"
    )
    lighting: bpy.props.EnumProperty(
        name="Lighting",
        description="How the emission-absorption preview is lit",
        items=[
            ("none", "None", "Emission and absorption only (the emission style's F12)"),
            ("shaded", "Shaded", "Blinn-Phong shading from the field's gradients, for shape cues"),
            ("lit", "Lit by the Scene", "Single scattering of the scene's suns and point lights with shadows, and the "
             "world: what the scattering style's F12 shows with no volume bounces"),
        ],
        default="none",
    )  # fmt: skip
    gradient_method: bpy.props.EnumProperty(
        name="Gradients",
        description="Where the shading's gradients come from",
        items=[
            ("auto", "Auto", "Precomputed while the texture takes at most 256 MB (faster), else on the fly"),
            ("central", "On the Fly", "Central differences of the field at every sample (no memory)"),
            ("texture", "Precomputed", "A gradient texture (8 bytes a voxel) made once per volume"),
        ],
        default="auto",
    )
    gradient_modulation: bpy.props.BoolProperty(
        name="Only Where It Changes",
        description="Mix the shading in by the gradient's size: flat regions keep their unlit colour",
        default=True,
    )
    shade_light: bpy.props.EnumProperty(
        name="Light",
        description="Where the shading's light comes from",
        items=[("headlight", "Headlight", "From the eye"), ("sun", "Scene Sun", "From the scene's first sun")],
        default="headlight",
    )
    shade_ambient: bpy.props.FloatProperty(name="Ambient", min=0.0, soft_max=1.0, default=0.3)
    shade_diffuse: bpy.props.FloatProperty(name="Diffuse", min=0.0, soft_max=1.0, default=0.7)
    shade_specular: bpy.props.FloatProperty(name="Specular", min=0.0, soft_max=1.0, default=0.3)
    shade_shininess: bpy.props.FloatProperty(name="Shininess", min=1.0, max=1000.0, default=32.0)
    shadow_resolution: bpy.props.IntProperty(
        name="Shadow Resolution",
        description="Shadow voxels along the volume's longest axis (the lit preview's transmittance volume)",
        min=8,
        max=512,
        default=64,
    )
    jitter: bpy.props.BoolProperty(
        name="Jitter", description="Randomise ray starts against wood-grain artefacts", default=False
    )
    use_scene_depth: bpy.props.BoolProperty(
        name="Occlusion",
        description="Stop rays at opaque scene geometry (reads the depth buffer each draw)",
        default=True,
    )
    use_clip_box: bpy.props.BoolProperty(
        name="Clip Box",
        description="Show only part of the volume's box (the preview, Cycles and EEVEE cut alike)",
        default=False,
        update=_tf_changed,
    )
    clip_min: bpy.props.FloatVectorProperty(
        name="Clip Min",
        description="Start of the shown part (box fractions)",
        size=3,
        min=0.0,
        max=1.0,
        default=(0.0, 0.0, 0.0),
        subtype="XYZ",
        update=_tf_changed,
    )
    clip_max: bpy.props.FloatVectorProperty(
        name="Clip Max",
        description="End of the shown part (box fractions)",
        size=3,
        min=0.0,
        max=1.0,
        default=(1.0, 1.0, 1.0),
        subtype="XYZ",
        update=_tf_changed,
    )
    use_clip_plane: bpy.props.BoolProperty(
        name="Clip Plane",
        description="Keep only the side of a plane object's local XY plane that its +Z points to "
        "(the preview, Cycles and EEVEE cut alike; move or animate the object)",
        default=False,
        update=_tf_changed,
    )
    clip_plane: bpy.props.PointerProperty(
        name="Plane Object",
        description="The object whose local XY plane cuts the volume (an Empty, say)",
        type=bpy.types.Object,
        poll=lambda self, obj: obj.type != "VOLUME",
        update=_tf_changed,
    )
    more_clip_planes: bpy.props.CollectionProperty(
        type=VolVizClipPlane, name="More Clip Planes", description="Clip planes after the first (up to six in all)"
    )
    classification: bpy.props.EnumProperty(
        name="Classification",
        description="How compositing applies the transfer function",
        items=[
            ("post", "Post", "Interpolate the value, then apply the TF (sharpest)"),
            ("pre", "Pre", "Apply the TF per voxel, then interpolate colour and extinction"),
            ("preintegrated", "Pre-Integrated", "Integrate the TF over each step (thin features at large steps)"),
        ],
    )
    slices: bpy.props.EnumProperty(
        name="Slices",
        description="Slice planes drawn with the volume",
        items=[
            ("none", "None", "No slices"),
            ("orthogonal", "Orthogonal", "Three orthogonal slices through a point"),
            ("multi", "Multi-Slice", "Evenly spaced semi-transparent slices along one axis"),
            ("plane", "Along a Plane", "One slice in any orientation: a plane object's local XY plane"),
        ],
        update=_slices_changed,
    )
    slice_plane: bpy.props.PointerProperty(
        name="Slice Plane",
        description="The object whose local XY plane the slice lies in (an Empty, say; move or rotate it)",
        type=bpy.types.Object,
        poll=lambda self, obj: obj.type != "VOLUME",
        update=_slices_changed,
    )
    slice_point: bpy.props.FloatVectorProperty(
        name="Slice Point",
        description="Where the orthogonal slices cross (box fractions)",
        size=3,
        min=0.0,
        max=1.0,
        default=(0.5, 0.5, 0.5),
        subtype="XYZ",
        update=_slices_changed,
    )
    slice_axis: bpy.props.EnumProperty(
        name="Axis",
        description="Axis of the multi-slice view",
        items=[("0", "X", ""), ("1", "Y", ""), ("2", "Z", "")],
        default="2",
        update=_slices_changed,
    )
    slice_count: bpy.props.IntProperty(
        name="Count", description="Slices in the multi-slice view", min=1, max=256, default=8, update=_slices_changed
    )
    slice_opacity: bpy.props.FloatProperty(
        name="Slice Opacity",
        description="1 = opaque slices",
        min=0.01,
        max=1.0,
        default=1.0,
        subtype="FACTOR",
        update=_slices_changed,
    )
    samples_per_voxel: bpy.props.FloatProperty(
        name="Samples per Voxel",
        description="Preview ray-march samples per voxel edge",
        min=0.05,
        max=64.0,
        default=2.0,
    )
    interactive_samples_per_voxel: bpy.props.FloatProperty(
        name="While Moving",
        description="Samples per voxel while the view moves or a movie plays (refined when it stops)",
        min=0.05,
        max=64.0,
        default=0.5,
    )
    quality: bpy.props.EnumProperty(
        name="Quality",
        description="Preview samples, classification and jitter, and Cycles samples, as one measured preset "
        "(Custom when edited)",
        items=QUALITY_ITEMS,
        get=_get_quality,
        set=_set_quality,
    )
    additive: bpy.props.BoolProperty(
        name="Add to Others",
        description="Add this volume's preview to what is behind it instead of compositing over it (the "
        "channels of a microscopy file, each with its own transfer function; set on import). Where "
        "channels overlap, the emission-absorption composite draws them as one medium, as Cycles does",
        default=False,
    )
    show_preview: bpy.props.BoolProperty(
        name="GPU Preview", description="Draw this volume with the VolViz ray-marcher in the viewport", default=True
    )
    texture_precision: bpy.props.EnumProperty(
        name="Texture",
        description="How the preview stores the volume on the GPU (core.texture_precision)",
        items=[
            ("auto", "Auto", "Float 32-bit while it fits the memory budget, then 16-bit before halving the resolution"),
            ("float32", "Float 32-bit", "The values as they are (4 bytes a voxel)"),
            ("half", "Half Float", "Normalised to the data range, 11 significant bits (2 bytes a voxel)"),
            ("unorm16", "16-bit", "Normalised to the data range, 65536 levels (2 bytes a voxel)"),
            ("unorm8", "8-bit", "Normalised to the data range, 256 levels (1 byte a voxel)"),
        ],
        default="auto",
    )
    preview_level: bpy.props.IntProperty(
        name="Level", description="Resolution level shown (0 = full, 1 = half, ...)", min=0
    )
    interpolate_steps: bpy.props.BoolProperty(
        name="Interpolate Steps",
        description="Slow-motion movies (baked with --stride): the preview blends the two time steps "
        "around a frame on the GPU instead of loading the baked in-between frame (the same values, "
        "read from 2 files per stride instead of one per frame)",
        default=True,
    )


classes = (
    VolVizColorPoint,
    VolVizExtinctionPoint,
    VolVizBand,
    VolVizLabel,
    VolVizClipPlane,
    VolVizIsosurface,
    VolVizObjectSettings,
)


def register_properties():
    bpy.types.Object.volviz = bpy.props.PointerProperty(type=VolVizObjectSettings)
    bpy.types.Scene.volviz_fit_eevee = bpy.props.BoolProperty(
        name="Fit EEVEE Volumetrics",
        description="Before each EEVEE render, fit its froxels to the VolViz volumes at the render's size and "
        "camera (as narrow as the memory allows, slices through the volumes' depth only)",
        default=False,
    )


def unregister_properties():
    del bpy.types.Scene.volviz_fit_eevee
    del bpy.types.Object.volviz
