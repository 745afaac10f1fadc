"""Render Preview Frame: the GPU preview through the scene camera into an image (``addon.preview_render``)."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.preview_render import render_object_preview
from ..addon.scene_snapshot import camera_from_blender
from ..core.errors import VolVizError


class VOLVIZ_OT_render_preview(bpy.types.Operator):
    """Render the active VolViz volume with the GPU preview through the scene camera into the image "VolViz Preview\""""

    bl_idname = "volviz.render_preview"
    bl_label = "Render Preview Frame"

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "VOLUME" and obj.volviz.is_volume and context.scene.camera is not None

    def execute(self, context):
        scene = context.scene
        try:
            camera = camera_from_blender(scene)
            pixels = render_object_preview(context.active_object, camera)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        image = bpy.data.images.get("VolViz Preview")
        if image is None or tuple(image.size) != (camera.width, camera.height):
            if image is not None:
                bpy.data.images.remove(image)
            image = bpy.data.images.new("VolViz Preview", camera.width, camera.height, alpha=True, float_buffer=True)
        image.pixels.foreach_set(np.ascontiguousarray(pixels[::-1]).ravel())
        self.report({"INFO"}, "Preview written to image 'VolViz Preview'")
        return {"FINISHED"}


classes = (VOLVIZ_OT_render_preview,)
