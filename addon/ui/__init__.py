"""Blender glue: property groups, panels, the draw handler and registration.

Registration is explicit and ordered; unregister runs in exact reverse. A
failure is never swallowed: a half-registered add-on is worse than an error.
"""

from __future__ import annotations

import bpy

from ...operators import (
    command_line,
    import_grid,
    import_mesh,
    import_particles,
    import_series,
    reference_check,
    render_preview,
    transfer_function_ops,
)
from . import panels, properties, step_prefetch, viewport_draw

# Modules whose ``classes`` are registered, in order (property groups first).
CLASS_MODULES = (
    properties,
    import_grid,
    import_mesh,
    import_particles,
    import_series,
    transfer_function_ops,
    render_preview,
    reference_check,
    panels,
)

_cli_handle = None


def _classes():
    return [cls for module in CLASS_MODULES for cls in module.classes]


def register():
    global _cli_handle
    for cls in _classes():
        bpy.utils.register_class(cls)
    properties.register_properties()
    bpy.types.TOPBAR_MT_file_import.append(import_grid.menu_import)
    bpy.types.TOPBAR_MT_file_import.append(import_particles.menu_import)
    bpy.types.TOPBAR_MT_file_import.append(import_mesh.menu_import)
    bpy.types.TOPBAR_MT_file_import.append(import_series.menu_import)
    viewport_draw.register_draw_handler()
    step_prefetch.register_handler()
    _cli_handle = bpy.utils.register_cli_command("volviz", command_line.main)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    step_prefetch.unregister_handler()
    viewport_draw.unregister_draw_handler()
    bpy.types.TOPBAR_MT_file_import.remove(import_series.menu_import)
    bpy.types.TOPBAR_MT_file_import.remove(import_mesh.menu_import)
    bpy.types.TOPBAR_MT_file_import.remove(import_particles.menu_import)
    bpy.types.TOPBAR_MT_file_import.remove(import_grid.menu_import)
    properties.unregister_properties()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
