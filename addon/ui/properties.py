"""Per-object VolViz settings (``bpy.types.Object.volviz``)."""

from __future__ import annotations

import bpy

from ...operators.volume_object import transfer_function_of


def _tf_changed(self, context):
    from ...operators.cycles_material import update_volume_material
    from . import preview_cache

    obj = self.id_data
    if not self.is_volume or obj.type != "VOLUME" or self.value_max <= self.value_min:
        return
    tf = transfer_function_of(self)
    if obj.data.materials and obj.data.materials[0] is not None:
        update_volume_material(obj.data.materials[0], self.field_name, tf, self.style)
    preview_cache.transfer_function_changed(obj, tf)


class VolVizObjectSettings(bpy.types.PropertyGroup):
    is_volume: bpy.props.BoolProperty(
        name="VolViz Volume", description="This object is a volume managed by VolViz", default=False
    )
    field_name: bpy.props.StringProperty(name="Field", description="Name of the grid that the transfer function reads")
    preset: bpy.props.EnumProperty(
        name="Preset",
        description="Colour map of the transfer function",
        items=[
            ("grey_ramp", "Grey Ramp", "Constant white"),
            ("cool_to_warm", "Cool to Warm", "Moreland's diverging map"),
        ],
        update=_tf_changed,
    )
    style: bpy.props.EnumProperty(
        name="Style",
        description="What the colour means in final renders",
        items=[
            ("scattering", "Scattering", "Colour is the single-scattering albedo, lit by the scene"),
            ("emission", "Emission", "Colour is emitted (emission-absorption, like the preview)"),
        ],
        update=_tf_changed,
    )
    value_min: bpy.props.FloatProperty(
        name="Min", description="Field value mapped to the start of the transfer function", update=_tf_changed
    )
    value_max: bpy.props.FloatProperty(
        name="Max",
        description="Field value mapped to the end of the transfer function",
        default=1.0,
        update=_tf_changed,
    )
    max_extinction: bpy.props.FloatProperty(
        name="Max Extinction",
        description="Extinction coefficient at Max, per metre (1/m)",
        min=0.0,
        soft_max=1000.0,
        default=10.0,
        update=_tf_changed,
    )
    samples_per_voxel: bpy.props.FloatProperty(
        name="Samples per Voxel",
        description="Preview ray-march samples per voxel edge",
        min=0.05,
        max=64.0,
        default=2.0,
    )
    show_preview: bpy.props.BoolProperty(
        name="GPU Preview", description="Draw this volume with the VolViz ray-marcher in the viewport", default=True
    )


classes = (VolVizObjectSettings,)


def register_properties():
    bpy.types.Object.volviz = bpy.props.PointerProperty(type=VolVizObjectSettings)


def unregister_properties():
    del bpy.types.Object.volviz
