"""The VolViz sidebar panel in the 3D viewport."""

from __future__ import annotations

import bpy


class VOLVIZ_PT_volume(bpy.types.Panel):
    bl_label = "VolViz"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "VolViz"

    def draw(self, context):
        layout = self.layout
        layout.operator("volviz.import_grid", icon="IMPORT")
        obj = context.active_object
        if obj is None or obj.type != "VOLUME" or not obj.volviz.is_volume:
            layout.label(text="Select a VolViz volume")
            return
        settings = obj.volviz
        layout.prop(settings, "show_preview")
        layout.prop(settings, "samples_per_voxel")
        box = layout.box()
        box.label(text=f"Transfer Function: {settings.field_name}")
        box.prop(settings, "preset")
        box.prop(settings, "style")
        row = box.row(align=True)
        row.prop(settings, "value_min")
        row.prop(settings, "value_max")
        box.prop(settings, "max_extinction")
        layout.operator("volviz.render_preview", icon="RENDER_STILL")


classes = (VOLVIZ_PT_volume,)
