"""Add Derived Field: a scalar of the active volume's vector grid for the transfer function
(each component, the magnitude, the divergence, the curl's magnitude: ``core.vector_fields``,
second-order differences in world axes), written to its own VDB beside the volume's and shown
as a new Volume object placed with the volume."""

from __future__ import annotations

from pathlib import Path

import bpy

from ..addon.bridge.import_grid import object_with_default_tf
from ..addon.bridge.streamline_curves import vector_grid_of
from ..addon.bridge.vdb_write import write_vdb
from ..addon.bridge.volume_object import active_volume
from ..core.errors import VolVizError
from ..core.vector_fields import DERIVATIVE_ORDER, DERIVED

DERIVED_ITEMS = [
    ("magnitude", "Magnitude", "|v|"),
    ("x", "X Component", "v_x"),
    ("y", "Y Component", "v_y"),
    ("z", "Z Component", "v_z"),
    ("divergence", "Divergence", f"div v (central differences, order {DERIVATIVE_ORDER})"),
    ("curl_magnitude", "Vorticity", f"|curl v| (central differences, order {DERIVATIVE_ORDER})"),
]
assert [key for key, _, _ in DERIVED_ITEMS] == list(DERIVED)


def add_derived_field(obj, name: str, grid_name: str | None = None, collection=None):
    """The derived scalar ``name`` of ``obj``'s vector grid as a new Volume object (its VDB beside)."""
    path = Path(bpy.path.abspath(obj.data.filepath))
    field = vector_grid_of(path, grid_name)
    volume = field.derived(name)
    out = path.with_name(f"{path.stem}_{volume.field_name}.vdb")
    write_vdb(out, [volume])
    made = object_with_default_tf(collection or bpy.context.collection, out, volume, f"{obj.name} {name}",
                                  source=path)  # fmt: skip
    made.matrix_world = obj.matrix_world.copy()
    return made


class VOLVIZ_OT_add_derived_field(bpy.types.Operator):
    """A scalar of the active volume's vector grid (component, magnitude, divergence, vorticity) as a new volume"""

    bl_idname = "volviz.add_derived_field"
    bl_label = "Add Derived Field"
    bl_options = {"REGISTER", "UNDO"}

    derived: bpy.props.EnumProperty(name="Field", items=DERIVED_ITEMS, default="curl_magnitude")
    vector_grid: bpy.props.StringProperty(name="Vector Grid", description="The grid (default: the only one)")

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None

    def execute(self, context):
        obj = active_volume(context)
        try:
            made = add_derived_field(obj, self.derived, self.vector_grid or None, context.collection)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        for other in context.selected_objects:
            other.select_set(False)
        made.select_set(True)
        context.view_layer.objects.active = made
        self.report({"INFO"}, f"{made.name!r} shows {made.volviz.field_name}")
        return {"FINISHED"}


classes = (VOLVIZ_OT_add_derived_field,)
