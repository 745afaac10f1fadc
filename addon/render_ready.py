"""What every import dialog offers so that F12 shows the data: frame the scene camera
(or add one) around every VolViz volume, and a world and key light from a look."""

from __future__ import annotations

import bpy

from .scene_setup import DEFAULT_LOOK, LOOK_NONE, LOOKS, apply_look, frame_camera

LOOK_ITEMS = [
    *((key, look.label, look.description) for key, look in LOOKS.items()),
    (LOOK_NONE, "Keep", "Leave the scene's world and lights as they are"),
]


class RenderReadyProperties:
    """Operator properties of the scene an import leaves (a mixin)."""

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

    def make_render_ready(self, context) -> None:
        """After the import made its objects: the camera, then the look (its key light
        comes from behind the camera)."""
        if self.frame_camera:
            frame_camera(context.scene)
        apply_look(context.scene, self.look)
