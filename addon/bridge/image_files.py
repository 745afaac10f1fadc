"""Images through Blender's image API: PNG (sRGB-encoded 8-bit) and EXR written, any read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...core.color_space import linear_to_srgb

# The one image datablock EXR frames are read through, kept between reads: removing an ID
# makes Cycles' persistent data sync the whole scene again, its volume octree included (a
# fixed cost of seconds a render), where a run of renders of one scene reuses it.
READ_BACK_IMAGE = ".volviz-read-back"


def read_image(path) -> np.ndarray:
    """(height, width, 4) float32 of an image file as Blender loads it (linear for EXR),
    row 0 at the top. An EXR is read through READ_BACK_IMAGE, pointed at each new file."""
    import bpy

    path = Path(path)
    image = bpy.data.images.get(READ_BACK_IMAGE)
    # Pointed at the file it last read, reload() keeps the old pixels: that file is read anew.
    if path.suffix.lower() == ".exr" and (image is None or Path(bpy.path.abspath(image.filepath)) != path):
        if image is None:
            image = bpy.data.images.load(str(path))
            image.name = READ_BACK_IMAGE
        else:
            image.filepath = str(path)
            image.reload()
        return _pixels(image)
    image = bpy.data.images.load(str(path))
    try:
        return _pixels(image)
    finally:
        bpy.data.images.remove(image)


def _pixels(image) -> np.ndarray:
    w, h = image.size
    pixels = np.empty(w * h * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    return np.ascontiguousarray(pixels.reshape(h, w, 4)[::-1])


def _save_with_blender(path, rgba: np.ndarray, *, float_buffer: bool, colorspace: str, file_format: str) -> Path:
    """Write (height, width, 4) values, row 0 at the top, through a temporary Blender image."""
    import bpy

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = rgba.shape[:2]
    image = bpy.data.images.new("volviz-image", w, h, alpha=float_buffer, float_buffer=float_buffer)
    try:
        image.colorspace_settings.name = colorspace
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1], dtype=np.float32).ravel())
        image.filepath_raw = str(path)
        image.file_format = file_format
        image.save()
    finally:
        bpy.data.images.remove(image)
    return path


def save_png(path, linear_rgb: np.ndarray) -> Path:
    """Save (height, width, 3|4) linear values, row 0 at the top, as an sRGB PNG."""
    rgb = np.asarray(linear_rgb)[..., :3]
    rgba = np.ones((*rgb.shape[:2], 4), dtype=np.float32)
    rgba[..., :3] = linear_to_srgb(rgb)
    return _save_with_blender(path, rgba, float_buffer=False, colorspace="sRGB", file_format="PNG")


def save_exr(path, linear_rgba: np.ndarray) -> Path:
    """Save (height, width, 3|4) linear float values, row 0 at the top, as a 32-bit
    OpenEXR with no view transform (values written as they are)."""
    data = np.asarray(linear_rgba, dtype=np.float32)
    rgba = np.ones((*data.shape[:2], 4), dtype=np.float32)
    rgba[..., : data.shape[2]] = data[..., :4]
    return _save_with_blender(path, rgba, float_buffer=True, colorspace="Non-Color", file_format="OPEN_EXR")


def save_image(path, linear_rgba: np.ndarray) -> Path:
    """PNG (sRGB, 8-bit) or EXR (linear float) by the file's extension."""
    suffix = Path(path).suffix.lower()
    if suffix == ".exr":
        return save_exr(path, linear_rgba)
    if suffix == ".png":
        return save_png(path, linear_rgba)
    from ...core.errors import VolVizError

    raise VolVizError("images are written as .png or .exr", path=path)
