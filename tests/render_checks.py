"""F12 as the tests press it: a scene rendered to an EXR and read back, and the pixels an
object adds to a render (where the frame with it differs from the frame without)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def rendered(scene, engine: str, out: Path) -> np.ndarray:
    """(height, width, 4) linear RGBA of the scene rendered with ``engine`` (row 0 at the top)."""
    import bpy

    scene.render.engine = engine
    scene.render.filepath = str(out)
    scene.render.image_settings.file_format = "OPEN_EXR"
    bpy.ops.render.render(write_still=True)
    image = bpy.data.images.load(str(out))
    try:
        pixels = np.array(image.pixels[:], dtype=np.float32).reshape(image.size[1], image.size[0], 4)
    finally:
        bpy.data.images.remove(image)
    return pixels[::-1]


def pixels_added_by(obj, scene, engine: str, folder: Path, difference: float) -> np.ndarray:
    """(height, width) bool: where the render with ``obj`` differs from the one without by more
    than ``difference`` (linear RGB); ``obj`` is shown again after."""
    with_it = rendered(scene, engine, folder / f"{obj.name}_{engine}_with.exr")
    obj.hide_render = True
    try:
        without = rendered(scene, engine, folder / f"{obj.name}_{engine}_without.exr")
    finally:
        obj.hide_render = False
    return np.abs(with_it[..., :3] - without[..., :3]).max(axis=-1) > difference
