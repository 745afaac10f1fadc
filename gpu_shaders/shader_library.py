"""What every GPU module shares: the GLSL sources beside this file, one cache of
compiled shader variants (each compiled on first use, never at import or
register time), and the uploads of NumPy arrays as float textures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SHADER_DIR = Path(__file__).parent

_compiled: dict = {}


def source(name: str) -> str:
    """The text of one GLSL file of this folder (``raymarch_frag.glsl``)."""
    return (SHADER_DIR / name).read_text()


def compiled(shader: str, variant: tuple, create_info):
    """The shader ``shader`` for one ``variant``, compiled on first use from
    ``create_info()`` (a ``gpu.types.GPUShaderCreateInfo``) and cached."""
    key = (shader, variant)
    found = _compiled.get(key)
    if found is None:
        import gpu

        found = _compiled[key] = gpu.shader.create_from_info(create_info())
    return found


def float_texture(size, texture_format: str, values: np.ndarray):
    """A float texture of ``size`` (an int, or (w, h) / (w, h, d), x fastest) holding
    ``values`` in their C order (float32; RGBA formats take 4 values a texel)."""
    import gpu

    flat = np.ascontiguousarray(values, dtype=np.float32).ravel()
    return gpu.types.GPUTexture(size, format=texture_format, data=gpu.types.Buffer("FLOAT", flat.size, flat))


def row_texture(rows: np.ndarray, width: int):
    """A ``width``-wide RGBA32F texture of (n, 4) rows, row-major, the last row padded
    with zeros (shaders find texel k at (k % width, k / width))."""
    height = max(1, -(-len(rows) // width))
    if len(rows) != height * width:
        padded = np.zeros((height * width, 4), dtype=np.float32)
        padded[: len(rows)] = rows
        rows = padded
    return float_texture((width, height), "RGBA32F", rows)
