"""Offscreen preview frames: the viewport's ray-marcher seen through a camera."""

from __future__ import annotations

import bpy
import numpy as np

from ..core.camera import Camera
from ..core.errors import VolVizError
from ..core.preview_settings import PreviewSettings
from ..gpu_shaders.gpu_context import init_gpu
from ..gpu_shaders.raymarch import VolumeResources, render_offscreen
from ..gpu_shaders.volume_fit import fit_to_gpu
from ..addon.scene_setup import camera_from_blender
from ..addon.vdb_files import read_vdb
from ..addon.volume_object import preview_settings_of, transfer_function_of, volume_file_at


def render_object_preview(obj, camera: Camera, settings: PreviewSettings | None = None) -> np.ndarray:
    """(height, width, 4) premultiplied RGBA of one VolViz volume object, at the
    finest level the GPU holds, with the object's preview settings unless given."""
    init_gpu()
    path = volume_file_at(obj)
    if path is None:
        raise VolVizError("the volume sequence shows nothing at this frame", element=obj.name)
    volume = read_vdb(path, obj.volviz.field_name or None)[0]
    volume, _level = fit_to_gpu(volume)
    if settings is None:
        settings = preview_settings_of(obj, volume)
    resources = VolumeResources.create(volume, transfer_function_of(obj.volviz))
    return render_offscreen(resources, camera, settings, np.array(obj.matrix_world))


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
