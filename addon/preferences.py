"""The add-on's Preferences (Edit > Preferences > Add-ons > VolViz): where imports
write their OpenVDB files when the .blend is not saved yet, and the preview's GPU
memory budgets."""

from __future__ import annotations

from pathlib import Path

import bpy

# The extension's own package ("bl_ext.user_default.volviz"): this module's parent's parent.
PACKAGE = __package__.rpartition(".")[0]


class VolVizPreferences(bpy.types.AddonPreferences):
    bl_idname = PACKAGE

    cache_folder: bpy.props.StringProperty(
        name="Cache Folder",
        description="Where imports write their OpenVDB files while the .blend is unsaved (empty: the extension's "
        "user folder); a saved .blend's imports go to //volviz/ beside it",
        subtype="DIR_PATH",
    )
    step_texture_budget_mb: bpy.props.IntProperty(
        name="Movie Textures (MB)",
        description="GPU memory a volume movie keeps for decoded steps (at least the three a blended frame needs)",
        min=0,
        default=1024,
        update=lambda self, context: _apply_budgets(self),
    )
    decode_budget_mb: bpy.props.IntProperty(
        name="Decoded Steps (MB)",
        description="Memory for steps decoded ahead of the frame shown",
        min=1,
        default=2048,
        update=lambda self, context: _apply_budgets(self),
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "cache_folder")
        row = layout.row()
        row.prop(self, "step_texture_budget_mb")
        row.prop(self, "decode_budget_mb")


def apply_saved_budgets() -> None:
    """The playback budgets of the saved Preferences (at registration; an edit applies its own)."""
    prefs = preferences()
    if prefs is not None:
        _apply_budgets(prefs)


def _apply_budgets(prefs) -> None:
    from . import preview_cache, step_prefetch

    preview_cache.STEP_TEXTURE_BUDGET = prefs.step_texture_budget_mb << 20
    step_prefetch.MEMORY_BUDGET = prefs.decode_budget_mb << 20


def preferences():
    """The add-on's preferences, or None where it is not registered as an add-on."""
    addon = bpy.context.preferences.addons.get(PACKAGE)
    return addon.preferences if addon is not None else None


def cache_folder() -> Path:
    """The Preferences' cache folder, or ``cache`` in the extension's user folder."""
    prefs = preferences()
    if prefs is not None and prefs.cache_folder:
        return Path(bpy.path.abspath(prefs.cache_folder))
    return Path(bpy.utils.extension_path_user(PACKAGE, path="cache", create=True))


classes = (VolVizPreferences,)
