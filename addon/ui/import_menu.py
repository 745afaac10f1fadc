"""File > Import > VolViz: one submenu holding every VolViz import, and drag and drop of
the files they read onto the 3D viewport or the outliner (``bpy.types.FileHandler``:
the same import operators run, with a dialog of their options: ``ImportDialog.invoke``)."""

from __future__ import annotations

import bpy
from bpy_extras.io_utils import poll_file_object_drop

from ...core.file_kinds import GRID_EXTENSIONS, MESH_EXTENSIONS, PARTICLE_EXTENSIONS

# The draw functions of the import operators' modules, in menu order (set at registration).
_entries: list = []


class VOLVIZ_MT_import(bpy.types.Menu):
    """Import volumes, particles, meshes and series into VolViz"""

    bl_idname = "VOLVIZ_MT_import"
    bl_label = "VolViz"

    def draw(self, context):
        for index, entry in enumerate(_entries):
            if index:
                self.layout.separator()
            entry(self, context)


def _menu_entry(self, context):
    self.layout.menu(VOLVIZ_MT_import.bl_idname)


def _file_handler(key: str, label: str, operator: str, extensions: tuple) -> type:
    attrs = {
        "__doc__": f"Drop {label} files to import them with VolViz",
        "bl_idname": f"VOLVIZ_FH_{key}",
        "bl_label": f"VolViz {label}",
        "bl_import_operator": operator,
        "bl_file_extensions": ";".join(extensions),
        "poll_drop": classmethod(lambda cls, context: poll_file_object_drop(context)),
    }
    return type(f"VOLVIZ_FH_{key}", (bpy.types.FileHandler,), attrs)


classes = (
    VOLVIZ_MT_import,
    _file_handler("grid", "Volume Grid", "volviz.import_grid", GRID_EXTENSIONS),
    _file_handler("particles", "SPH Particles", "volviz.import_particles", PARTICLE_EXTENSIONS),
    _file_handler("mesh", "FE Mesh", "volviz.import_fe_mesh", MESH_EXTENSIONS),
)


def add_to_file_menu(entries) -> None:
    """Show the submenu in File > Import with these entries (draw functions)."""
    _entries[:] = entries
    bpy.types.TOPBAR_MT_file_import.append(_menu_entry)


def remove_from_file_menu() -> None:
    bpy.types.TOPBAR_MT_file_import.remove(_menu_entry)
    _entries.clear()
