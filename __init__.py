"""VolViz: scientific volumes and SPH simulations in Blender.

This file only registers the extension; everything else lives in the
packages beside it (see README.md). Nothing is imported until Blender calls
register(), so the bpy-free core stays importable without Blender.
"""


def register():
    from .addon import ui

    ui.register()


def unregister():
    from .addon import ui

    ui.unregister()
