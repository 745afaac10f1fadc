"""Offscreen preview frames: the viewport's ray-marcher seen through a camera."""

from __future__ import annotations

import numpy as np

from ...core.camera import Camera
from ...core.errors import VolVizError
from ...core.label_maps import LabelTable
from ...core.preview_settings import PreviewSettings
from ...core.sparse_volume import SparseVolume
from ...gpu_shaders import polylines, raymarch, slices
from ...gpu_shaders.gpu_context import init_gpu
from ...gpu_shaders.raymarch import VolumeResources, render_offscreen
from ...gpu_shaders.volume_fit import fit_with_precision
from .object_settings import preview_settings_of, slice_settings_of
from .sequence_frames import volume_file_at
from .tf_settings import transfer_function_of
from .vdb_read import read_vdb_preview


def preview_resources(volume, tf, request: str = "auto"):
    """(VolumeResources, level) of a volume on the GPU: at the finest level the GPU holds,
    in the texture precision ``request`` asks for ("auto": float32, or 16 bits before the
    resolution is halved; a log-scale TF or a label map always float32), with the TF's LUT."""
    init_gpu()
    if isinstance(volume, SparseVolume):  # its brick atlas, at full resolution
        return VolumeResources.create_sparse(volume, tf), 0
    if getattr(tf, "log_scale", False) or isinstance(tf, LabelTable):
        request = "float32"
    shown, level, precision = fit_with_precision(volume, request)
    return VolumeResources.create(shown, tf, precision), level


def render_object_preview(obj, camera: Camera, settings: PreviewSettings | None = None) -> np.ndarray:
    """(height, width, 4) premultiplied RGBA of one VolViz volume object, at the
    finest level the GPU holds, with the object's preview settings unless given."""
    path = volume_file_at(obj)
    if path is None:
        raise VolVizError("the volume sequence shows nothing at this frame", element=obj.name)
    volume = read_vdb_preview(path, obj.volviz.field_name or None)
    resources, _level = preview_resources(volume, transfer_function_of(obj.volviz), obj.volviz.texture_precision)
    if settings is None:
        settings = preview_settings_of(obj, resources.volume)
    return render_offscreen(resources, camera, settings, np.array(obj.matrix_world))


def draw_with_slices(drawable, view: np.ndarray, projection: np.ndarray, depth=None, lines=()) -> None:
    """Draw (object, (resources, object_to_world, settings)) pairs: the volumes back to front,
    then each object's slices. The one drawing order of the viewport and of F12 with the
    VolViz engine (``addon.ui.preview_engine``).

    lines : polylines drawn first, opaque (``streamline_curves.drawn_lines``): their depth
    stops the rays, so they sit inside the volumes (the viewport's own drawing of curves does
    this through the scene depth)."""
    if lines:
        polylines.draw_polylines(lines, view, projection)
        depth = _framebuffer_depth()
    raymarch.draw_volumes([item for _, item in drawable], view, projection, depth)
    for obj, (resources, object_to_world, _settings) in drawable:
        slice_settings = slice_settings_of(obj)
        if slice_settings is not None:
            slices.draw_slices(resources, object_to_world, view, projection, slice_settings)


def _framebuffer_depth():
    """The bound framebuffer's depth so far, as the ray-marcher's depth texture."""
    import gpu

    _x, _y, w, h = gpu.state.viewport_get()
    depth = gpu.state.active_framebuffer_get().read_depth(0, 0, w, h)
    depth.dimensions = w * h
    return raymarch.depth_texture_from(np.array(depth, dtype=np.float32).reshape(h, w))
