"""Offscreen preview frames: the viewport's ray-marcher seen through a camera."""

from __future__ import annotations

import numpy as np

from ..core.camera import Camera
from ..core.errors import VolVizError
from ..core.preview_settings import PreviewSettings
from ..gpu_shaders.gpu_context import init_gpu
from ..gpu_shaders.raymarch import VolumeResources, render_offscreen
from ..gpu_shaders.volume_fit import fit_to_gpu
from .vdb_files import read_vdb
from .volume_object import preview_settings_of, transfer_function_of, volume_file_at


def preview_resources(volume, tf):
    """(VolumeResources, level) of a volume on the GPU: at the finest level the GPU holds
    (``fit_to_gpu``), with the transfer function's LUT."""
    init_gpu()
    shown, level = fit_to_gpu(volume)
    return VolumeResources.create(shown, tf), level


def render_object_preview(obj, camera: Camera, settings: PreviewSettings | None = None) -> np.ndarray:
    """(height, width, 4) premultiplied RGBA of one VolViz volume object, at the
    finest level the GPU holds, with the object's preview settings unless given."""
    path = volume_file_at(obj)
    if path is None:
        raise VolVizError("the volume sequence shows nothing at this frame", element=obj.name)
    volume = read_vdb(path, obj.volviz.field_name or None)[0]
    resources, _level = preview_resources(volume, transfer_function_of(obj.volviz))
    if settings is None:
        settings = preview_settings_of(obj, resources.volume)
    return render_offscreen(resources, camera, settings, np.array(obj.matrix_world))
