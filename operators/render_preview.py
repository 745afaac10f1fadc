"""Render Preview Frame: the GPU preview through the scene camera into an image (``addon.bridge.preview_render``)."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.bridge.preview_render import render_object_preview
from ..addon.bridge.scene_snapshot import camera_from_blender
from ..addon.bridge.volume_object import active_volume
from ..core import stereo
from ..core.errors import VolVizError


class VOLVIZ_OT_render_preview(bpy.types.Operator):
    """Render the active VolViz volume with the GPU preview through the scene camera into the image "VolViz Preview\""""

    bl_idname = "volviz.render_preview"
    bl_label = "Render Preview Frame"
    bl_options = {"REGISTER"}  # the redo panel: Stereo Separation
    stereo_separation: bpy.props.FloatProperty(
        name="Stereo Separation",
        description="Above 0: a parallel stereo pair, the eyes this far apart (scene units): 'VolViz Preview' "
        "side by side, 'VolViz Preview Anaglyph' red-cyan",
        min=0.0,
        default=0.0,
        subtype="DISTANCE",
    )

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None and context.scene.camera is not None

    def execute(self, context):
        scene = context.scene
        obj = context.active_object
        try:
            camera = camera_from_blender(scene)
            if self.stereo_separation > 0:
                left, right = (render_object_preview(obj, eye) for eye in stereo.eyes(camera, self.stereo_separation))
                images = {"VolViz Preview": stereo.side_by_side(left, right)}
                images["VolViz Preview Anaglyph"] = stereo.anaglyph(left, right)
            else:
                images = {"VolViz Preview": render_object_preview(obj, camera)}
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        for name, pixels in images.items():
            _store(name, pixels)
        self.report({"INFO"}, f"Preview written to image(s) {', '.join(repr(n) for n in images)}")
        return {"FINISHED"}


def _store(name: str, pixels: np.ndarray) -> None:
    """Write (height, width, 4) pixels, row 0 at the top, into the float image ``name``."""
    height, width = pixels.shape[:2]
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != (width, height):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.ascontiguousarray(pixels[::-1], dtype=np.float32).ravel())


classes = (VOLVIZ_OT_render_preview,)
