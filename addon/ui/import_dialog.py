"""What every VolViz import dialog shares: the Output field, a dropped file's dialog,
and the scene it leaves so that F12 shows the data (the scene camera framed around
every VolViz volume, or one added, and a world and key light from a look)."""

from __future__ import annotations

from pathlib import Path

import bpy
from bpy_extras.io_utils import ImportHelper

from ..bridge.eevee_render import fit_volumetrics
from ..bridge.render_setup import engine_of
from ..bridge.scene_setup import DEFAULT_LOOK, LOOK_NONE, LOOKS, apply_look, frame_camera
from .output_paths import import_output

LOOK_ITEMS = [
    *((key, look.label, look.description) for key, look in LOOKS.items()),
    (LOOK_NONE, "Keep", "Leave the scene's world and lights as they are"),
]


class ImportDialog(ImportHelper):
    """A mixin of the import operators (before ``bpy.types.Operator`` in the bases)."""

    output: bpy.props.StringProperty(
        name="Output",
        description="The OpenVDB file to write, or a folder for it (empty: //volviz/ beside the saved .blend, "
        "else the cache folder of the add-on's Preferences; never over an existing file)",
        subtype="FILE_PATH",
    )
    frame_camera: bpy.props.BoolProperty(
        name="Frame Camera",
        description="Aim the scene camera (or a new one) so that every VolViz volume is in view, clipped around them",
        default=True,
    )
    look: bpy.props.EnumProperty(
        name="Look",
        description="The world and key light the import sets (Keep: leave them as they are)",
        items=LOOK_ITEMS,
        default=DEFAULT_LOOK,
    )

    def invoke(self, context, event):
        """A dropped file (the path set) opens a dialog of the import's options; the menu
        opens the file browser."""
        return self.invoke_popup(context)

    def vdb_output(self) -> Path:
        return import_output(self.filepath, self.output)

    def make_render_ready(self, context) -> None:
        """After the import made its objects: the camera, then the look (its key light
        comes from behind the camera); an EEVEE scene's froxels fitted to the volumes (its
        defaults blur them over 8 pixels and spend most slices outside them)."""
        if self.frame_camera:
            frame_camera(context.scene)
        apply_look(context.scene, self.look)
        if engine_of(context.scene) == "eevee":
            context.scene.volviz_fit_eevee = True  # and again before each render, at its size
            fit_volumetrics(context.scene)
