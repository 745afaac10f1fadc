"""File > Import > FE Mesh, and converting one more mesh field: the operators (the work is
``addon.bridge.import_mesh``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.fields_on_demand import AddFieldOperator, field_menu
from ..addon.bridge.grid_target import GridTargetProperties
from ..addon.bridge.import_mesh import SOURCE_KEY, convert_field, finish_mesh_import
from ..addon.bridge.resample_passes import fe_pass
from ..addon.ui.import_dialog import ImportDialog
from ..addon.ui.stepped_operator import SteppedOperator
from ..core.file_kinds import MESH_EXTENSIONS
from ..core.mesh_pipeline import mesh_steps

_field_items = field_menu(SOURCE_KEY, "convert")


class VOLVIZ_OT_convert_mesh_field(AddFieldOperator, bpy.types.Operator):
    """Show another field of this mesh volume, converting it onto the same grid first when needed"""

    bl_idname = "volviz.convert_mesh_field"
    bl_label = "Convert Mesh Field"
    source_key = SOURCE_KEY
    add_field = staticmethod(convert_field)
    field_name: bpy.props.EnumProperty(name="Field", description="The mesh field to show", items=_field_items)


class VOLVIZ_OT_import_fe_mesh(SteppedOperator, GridTargetProperties, ImportDialog, bpy.types.Operator):
    """Import a finite-element mesh and scan-convert its fields to a volume on the GPU (Esc cancels)"""

    bl_idname = "volviz.import_fe_mesh"
    bl_label = "Import FE Mesh (VolViz)"
    cancel_message = "Mesh import cancelled; nothing made"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ".vtu"
    filter_glob: bpy.props.StringProperty(default=";".join(f"*{e}" for e in MESH_EXTENSIONS), options={"HIDDEN"})
    fields: bpy.props.StringProperty(
        name="Fields", description="Comma-separated point or cell data to convert (empty: the first)"
    )
    vectors: bpy.props.StringProperty(
        name="Vector Fields",
        description="Comma-separated point or cell vectors kept as vectors (a vector grid for streamlines and "
        "glyphs; its magnitude a field)",
    )
    surface: bpy.props.BoolProperty(name="Outer Surface", description="Also make the mesh's outer surface (wireframe)")

    def _start(self):
        fields = tuple(f.strip() for f in self.fields.split(",") if f.strip()) or None
        vectors = tuple(v.strip() for v in self.vectors.split(",") if v.strip())
        self._steps = mesh_steps(
            self.filepath, fe_pass(self.backend), fields=fields, vectors=vectors, **self.grid_options()
        )

    def _finish(self, context, result):
        result = finish_mesh_import(
            result, path=self.filepath, vdb_path=self.vdb_output(), collection=context.collection, surface=self.surface
        )
        for other in context.selected_objects:
            other.select_set(False)
        obj = bpy.data.objects[result.object_names[0]]
        obj.select_set(True)
        context.view_layer.objects.active = obj
        self.make_render_ready(context)
        r = result.report.as_dict()
        self.report({"INFO"}, f"{r['cells']} cells to {result.grid.shape}: {r['active_voxels']} voxels inside")


classes = (VOLVIZ_OT_import_fe_mesh, VOLVIZ_OT_convert_mesh_field)


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_fe_mesh.bl_idname, text="FE Mesh")
