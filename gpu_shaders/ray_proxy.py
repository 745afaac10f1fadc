"""What every ray-marching pass shares: the proxy cube each draws (its back faces give one
fragment a pixel, the camera inside too), matrices handed to the gpu module, and the most
steps a ray takes."""

from __future__ import annotations

import numpy as np

MAX_STEPS = 1 << 16

# The unit cube as 12 outward-facing (counter-clockwise seen from outside) triangles,
# two to a line with the face they cover (fmt: skip keeps the pairs).
CUBE_VERTICES = [(x, y, z) for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]
CUBE_TRIANGLES = [
    (0, 1, 3), (0, 3, 2),  # x = 0
    (4, 6, 7), (4, 7, 5),  # x = 1
    (0, 4, 5), (0, 5, 1),  # y = 0
    (2, 3, 7), (2, 7, 6),  # y = 1
    (0, 2, 6), (0, 6, 4),  # z = 0
    (1, 5, 7), (1, 7, 3),  # z = 1
]  # fmt: skip

_batch_cache: dict = {}


def cube_batch(shader):
    """The unit cube's batch for ``shader`` (made once per shader)."""
    from gpu_extras.batch import batch_for_shader

    batch = _batch_cache.get(id(shader))
    if batch is None:
        batch = batch_for_shader(shader, "TRIS", {"pos": CUBE_VERTICES}, indices=CUBE_TRIANGLES)
        _batch_cache[id(shader)] = batch
    return batch


def proxy_shader_info(name: str):
    """The part of a ray-marching pass's ``GPUShaderCreateInfo`` every pass shares: the cube's
    vertices in, their clip position handed on (each fragment rebuilds its ray from it),
    the ``model_view_projection`` push constant, one RGBA out, the transfer-function LUT's
    constants and MAX_STEPS, and the proxy's vertex shader. The caller adds its uniforms,
    samplers, defines and fragment source."""
    import gpu

    from ..core.transfer_function import LOG_FLOOR, LUT_SIZE
    from .shader_library import source

    iface = gpu.types.GPUStageInterfaceInfo(f"volviz_{name}_iface")
    iface.smooth("VEC4", "clip_pos")
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_out(iface)
    info.push_constant("MAT4", "model_view_projection")
    info.fragment_out(0, "VEC4", "frag_color")
    info.define("LUT_SIZE", str(LUT_SIZE))
    info.define("LOG_FLOOR", repr(LOG_FLOOR))
    info.define("MAX_STEPS", str(MAX_STEPS))
    info.vertex_source(source("raymarch_vert.glsl"))
    return info


def gpu_matrix(m: np.ndarray):
    """A 4x4 numpy matrix as the mathutils Matrix the gpu module takes."""
    from mathutils import Matrix

    return Matrix(m.tolist())


def texture_planes(world_planes, tex_to_world: np.ndarray, count: int | None = None) -> np.ndarray:
    """(count or len, 4) texture-space planes of world planes (n, d) keeping n.p + d >= 0: with
    p = M q + t they keep (M^T n).q + (n.t + d) >= 0 (rows past the planes zero)."""
    out = np.zeros((len(world_planes) if count is None else count, 4))
    for k, plane in enumerate(world_planes):
        n, d = np.asarray(plane[:3], dtype=np.float64), float(plane[3])
        out[k] = (*(tex_to_world[:3, :3].T @ n), n @ tex_to_world[:3, 3] + d)
    return out
