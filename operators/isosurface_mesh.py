"""Isosurface to Mesh: the preview's isosurface as a mesh Cycles and EEVEE render (``addon.bridge.isosurface_mesh``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.isosurface_mesh import isosurfaces_of, make_isosurface
from ..addon.ui.volume_operators import MeshesForRenders


class VOLVIZ_OT_isosurface_mesh(MeshesForRenders, bpy.types.Operator):
    """Make the active volume's isosurfaces meshes that Cycles and EEVEE render (they follow the
    Threshold and More Isosurfaces)"""

    bl_idname = "volviz.isosurface_mesh"
    bl_label = "Isosurface to Mesh"
    bl_options = {"REGISTER", "UNDO"}

    hide_volume: bpy.props.BoolProperty(
        name="Hide Volume in Renders",
        description="Render the surface alone, as the preview's isosurface mode shows it",
        default=True,
    )

    def make(self, obj) -> str:
        mesh_obj = make_isosurface(obj, hide_volume=False)  # the mixin hides the volume
        count = len(isosurfaces_of(obj))
        more = f" and {count - 1} more" if count > 1 else ""
        return f"Isosurface mesh '{mesh_obj.name}' at threshold {obj.volviz.iso_value:g}{more}"


classes = (VOLVIZ_OT_isosurface_mesh,)
