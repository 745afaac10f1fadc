"""Linear frames out of Blender's renderers: the output every VolViz render pins, and one
still rendered as F12 renders it, into a temporary EXR read back as an array."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ...core.errors import VolVizError
from ...core.terminal import captured_output
from .image_files import read_image


def use_engine(scene, engine_id: str) -> None:
    """Make ``engine_id`` the scene's render engine. Assigned only when it differs: setting
    the engine, even to itself, frees Cycles' persistent data, and the next render builds its
    volume octree again (a fixed cost of seconds: docs/benchmarks.md, "F12 with each engine")."""
    if scene.render.engine != engine_id:
        scene.render.engine = engine_id


def pin_linear_output(scene) -> None:
    """Standard view transform, no look, exposure 0, gamma 1; 32-bit ZIP (lossless) OpenEXR:
    the frames hold the renderer's linear values, for comparison and for the arrays."""
    view = scene.view_settings
    view.view_transform = "Standard"
    view.look = "None"
    view.exposure = 0.0
    view.gamma = 1.0
    set_exr_output(scene.render.image_settings)


def set_exr_output(image) -> None:
    image.file_format = "OPEN_EXR"
    image.color_depth = "32"
    image.exr_codec = "ZIP"


def render_still(scene) -> np.ndarray:
    """Render the scene camera's view with the scene's engine (``bpy.ops.render.render``,
    as F12): (height, width, 4) float32 of the EXR it writes, row 0 at the top. The scene's
    output path and format are put back afterwards."""
    import bpy

    render, image = scene.render, scene.render.image_settings
    saved = (render.filepath, image.file_format, image.color_depth, image.exr_codec)
    with tempfile.TemporaryDirectory(prefix="volviz-frame-") as tmp:
        path = Path(tmp) / "frame.exr"
        render.filepath = str(path)
        set_exr_output(image)  # a scene saved for PNG frames would write frame.png
        try:
            with captured_output():  # Blender's "Saved:" line, the engines' progress and compile logs
                bpy.ops.render.render(write_still=True, scene=scene.name)
        finally:
            render.filepath, image.file_format, image.color_depth, image.exr_codec = saved
        if not path.is_file():
            raise VolVizError(f"{scene.render.engine} rendered nothing (see the messages above)", element="render")
        return read_image(path)
