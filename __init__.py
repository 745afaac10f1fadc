"""VolViz: scientific volumes and SPH simulations in Blender.

This file only registers the extension: the property groups, operators and
panels in a literal order, the File > Import entries, the viewport's draw and
frame handlers and the ``volviz`` command. Everything else lives in the
packages beside it (see README.md, and docs/contributing.md for the layers); the
Python library's names (``import volviz; volviz.read(...)``) are looked up in ``api/``.
Nothing is imported until Blender calls register(), so the bpy-free ``core``
stays importable without Blender.

Registration is explicit and ordered; unregister runs in exact reverse. A
failure is never swallowed: a half-registered add-on is worse than an error.
"""

_cli_handle = None


def __getattr__(name):
    """The Python library's names (``volviz.read``, ``volviz.Scene``, ...: ``api/``), imported
    on first use; registering the extension imports none of them."""
    from .api import public_attribute

    return public_attribute(__name__, name)


def __dir__():
    from .api import PUBLIC

    return sorted([*globals(), *PUBLIC, "__version__"])


def _modules():
    """The modules whose ``classes`` are registered, in order (property groups first),
    and the import menu entries, in menu order."""
    from .addon.ui import import_menu, legend_overlay, panels, preferences, preview_engine, properties
    from .operators import (
        clip_plane,
        derived_fields,
        glyphs,
        import_grid,
        import_mesh,
        import_particles,
        import_series,
        isosurface_mesh,
        isosurfaces,
        pathlines,
        plot_over_line,
        render_check,
        render_preview,
        slice_meshes,
        streamlines,
        transfer_function_ops,
        viewport_probe,
    )

    class_modules = (
        preferences,
        properties,
        legend_overlay,
        import_grid,
        import_mesh,
        import_particles,
        import_series,
        transfer_function_ops,
        render_preview,
        render_check,
        isosurface_mesh,
        slice_meshes,
        streamlines,
        pathlines,
        glyphs,
        derived_fields,
        viewport_probe,
        plot_over_line,
        clip_plane,
        isosurfaces,
        panels,
        import_menu,
        preview_engine,
    )
    menus = (import_grid.menu_import, import_particles.menu_import, import_mesh.menu_import, import_series.menu_import)
    return class_modules, menus


def register():
    global _cli_handle
    import bpy

    from .addon.ui import (
        frame_handler,
        import_menu,
        legend_overlay,
        preferences,
        preview_engine,
        properties,
        tf_editor,
        viewport_draw,
    )
    from .cli import command_line

    class_modules, menus = _modules()
    for module in class_modules:
        for cls in module.classes:
            bpy.utils.register_class(cls)
    properties.register_properties()
    preferences.apply_saved_budgets()
    import_menu.add_to_file_menu(menus)
    preview_engine.register_compatible_panels()
    viewport_draw.register_draw_handler()
    frame_handler.register_handler()
    tf_editor.register()
    legend_overlay.register()
    _cli_handle = bpy.utils.register_cli_command("volviz", command_line.main)


def unregister():
    global _cli_handle
    import bpy

    from .addon.ui import (
        frame_handler,
        import_menu,
        legend_overlay,
        preview_engine,
        properties,
        tf_editor,
        viewport_draw,
    )

    class_modules, _menus = _modules()
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    legend_overlay.unregister()
    tf_editor.unregister()
    frame_handler.unregister_handler()
    viewport_draw.unregister_draw_handler()
    import_menu.remove_from_file_menu()
    preview_engine.unregister_compatible_panels()
    properties.unregister_properties()
    for module in reversed(class_modules):
        for cls in reversed(module.classes):
            bpy.utils.unregister_class(cls)
