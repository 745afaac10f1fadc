"""Writing images: PNG (sRGB-encoded 8-bit) through Blender's image API."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function on [0, 1] (values clipped first)."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def save_png(path, linear_rgb: np.ndarray) -> Path:
    """Save (height, width, 3|4) linear values, row 0 at the top, as an sRGB PNG."""
    import bpy

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rgb = np.asarray(linear_rgb)[..., :3]
    h, w = rgb.shape[:2]
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = linear_to_srgb(rgb)
    image = bpy.data.images.new("volviz-png", w, h, alpha=False, float_buffer=False)
    try:
        image.colorspace_settings.name = "sRGB"
        image.pixels.foreach_set(np.ascontiguousarray(rgba[::-1]).ravel())
        image.filepath_raw = str(path)
        image.file_format = "PNG"
        image.save()
    finally:
        bpy.data.images.remove(image)
    return path
