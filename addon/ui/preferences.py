"""The add-on's Preferences (Edit > Preferences > Add-ons > VolViz): where imports
write their OpenVDB files when the .blend is not saved yet, the preview's GPU
memory budgets and the volume movies' playback cache."""

from __future__ import annotations

from pathlib import Path

import bpy

from ..bridge.extension import PACKAGE


def _apply_budgets(prefs) -> None:
    from ..bridge import preview_cache, step_prefetch

    preview_cache.STEP_TEXTURE_BUDGET = prefs.step_texture_budget_mb << 20
    step_prefetch.MEMORY_BUDGET = prefs.decode_budget_mb << 20
    step_prefetch.USE_PLAYBACK_CACHE = prefs.playback_cache != "OFF"
    if step_prefetch.USE_PLAYBACK_CACHE:
        step_prefetch.PLAYBACK_CACHE_PRECISION = prefs.playback_cache


def _budgets_edited(prefs, _context) -> None:
    _apply_budgets(prefs)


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
        update=_budgets_edited,
    )
    decode_budget_mb: bpy.props.IntProperty(
        name="Decoded Steps (MB)",
        description="Memory for steps decoded ahead of the frame shown",
        min=1,
        default=2048,
        update=_budgets_edited,
    )
    playback_cache: bpy.props.EnumProperty(
        name="Playback Cache",
        description="Keep each decoded movie step on disk (.volviz-playback beside the VDBs) in the form the "
        "preview uploads, so a movie longer than memory streams without decoding its VDBs again",
        items=(
            ("float32", "Float", "The decoded voxels as they are (fastest to read back)"),
            ("half", "Half Float", "Half the disk space; relative error up to 2^-11, slower to read back"),
            ("OFF", "Off", "Decode every step from its VDB each time it plays"),
        ),
        default="float32",
        update=_budgets_edited,
    )

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "cache_folder")
        row = layout.row()
        row.prop(self, "step_texture_budget_mb")
        row.prop(self, "decode_budget_mb")
        layout.prop(self, "playback_cache")


def apply_saved_budgets() -> None:
    """The playback budgets of the saved Preferences (at registration; an edit applies its own)."""
    prefs = preferences()
    if prefs is not None:
        _apply_budgets(prefs)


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
