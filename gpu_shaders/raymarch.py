"""The GPU ray-marcher: shader variants, volume textures, and one draw call
used by both the viewport draw handler and offscreen renders.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..addon.camera import Camera
from ..addon.preview_settings import PreviewSettings
from ..addon.transfer_function import LOG_FLOOR, LUT_SIZE, TransferFunction
from ..addon.volume import Volume

SHADER_DIR = Path(__file__).parent
MAX_STEPS = 1 << 16

# The unit cube as 12 outward-facing (counter-clockwise seen from outside) triangles.
CUBE_VERTICES = [(x, y, z) for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]
CUBE_TRIANGLES = [
    (0, 1, 3),
    (0, 3, 2),  # x = 0
    (4, 6, 7),
    (4, 7, 5),  # x = 1
    (0, 4, 5),
    (0, 5, 1),  # y = 0
    (2, 3, 7),
    (2, 7, 6),  # y = 1
    (0, 2, 6),
    (0, 6, 4),  # z = 0
    (1, 5, 7),
    (1, 7, 3),  # z = 1
]

# Per-draw parameters in one uniform block (std140: two mat4, one vec4).
RAYMARCH_PARAMS_STRUCT = """
struct RaymarchParams {
  mat4 ndc_to_tex;
  mat4 tex_to_world;
  vec4 value_step;
};
"""

_shader_cache: dict = {}
_batch_cache: dict = {}


def _source(name: str) -> str:
    return (SHADER_DIR / name).read_text()


def shader_for(defines: tuple[tuple[str, str], ...]):
    """The compiled ray-march shader for one variant (compiled on first use, cached)."""
    import gpu

    shader = _shader_cache.get(defines)
    if shader is not None:
        return shader
    iface = gpu.types.GPUStageInterfaceInfo("volviz_raymarch_iface")
    iface.smooth("VEC4", "clip_pos")
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_out(iface)
    info.push_constant("MAT4", "model_view_projection")
    info.typedef_source(RAYMARCH_PARAMS_STRUCT)
    info.uniform_buf(0, "RaymarchParams", "params")
    info.sampler(0, "FLOAT_3D", "volume_tex")
    info.sampler(1, "FLOAT_1D", "tf_lut")
    info.fragment_out(0, "VEC4", "frag_color")
    info.define("LUT_SIZE", str(LUT_SIZE))
    info.define("LOG_FLOOR", repr(LOG_FLOOR))
    info.define("MAX_STEPS", str(MAX_STEPS))
    for name, value in defines:
        info.define(name, value)
    info.vertex_source(_source("raymarch_vert.glsl"))
    info.fragment_source(_source("raymarch_frag.glsl"))
    shader = gpu.shader.create_from_info(info)
    _shader_cache[defines] = shader
    return shader


def variant_defines(settings: PreviewSettings, tf: TransferFunction) -> tuple[tuple[str, str], ...]:
    """The shader variant for these settings and this TF (log scale is compiled in)."""
    return settings.defines + ((("LOG_SCALE", "1"),) if tf.log_scale else ())


def _cube_batch(shader):
    from gpu_extras.batch import batch_for_shader

    batch = _batch_cache.get(id(shader))
    if batch is None:
        batch = batch_for_shader(shader, "TRIS", {"pos": CUBE_VERTICES}, indices=CUBE_TRIANGLES)
        _batch_cache[id(shader)] = batch
    return batch


def upload_volume_texture(volume: Volume):
    """3D R32F texture of the volume (x fastest, as GL expects)."""
    import gpu

    flat = np.ravel(volume.data, order="F").astype(np.float32, copy=False)
    buffer = gpu.types.Buffer("FLOAT", flat.size, flat)
    return gpu.types.GPUTexture(volume.shape, format="R32F", data=buffer)


def upload_lut_texture(tf: TransferFunction):
    """1D RGBA32F texture: colour in RGB, extinction sigma (1/m) in A."""
    import gpu

    table = tf.lut(LUT_SIZE)
    buffer = gpu.types.Buffer("FLOAT", table.size, table.ravel())
    return gpu.types.GPUTexture(LUT_SIZE, format="RGBA32F", data=buffer)


@dataclass
class VolumeResources:
    """The GPU-side copy of one volume and its TF."""

    volume: Volume
    tf: TransferFunction
    volume_tex: object
    lut_tex: object

    @classmethod
    def create(cls, volume: Volume, tf: TransferFunction) -> VolumeResources:
        return cls(volume, tf, upload_volume_texture(volume), upload_lut_texture(tf))

    def set_transfer_function(self, tf: TransferFunction) -> None:
        self.tf = tf
        self.lut_tex = upload_lut_texture(tf)


def _gpu_matrix(m: np.ndarray):
    from mathutils import Matrix

    return Matrix(m.tolist())


def draw_volume(
    resources: VolumeResources,
    object_to_world: np.ndarray,
    view: np.ndarray,
    projection: np.ndarray,
    settings: PreviewSettings,
) -> None:
    """Draw one volume into the bound framebuffer (premultiplied RGBA).

    object_to_world : (4, 4) the Blender object's matrix (identity offscreen);
    view, projection : (4, 4) OpenGL camera matrices. All products are
    formed in float64 here and sent once, so the shader only sees matrices
    of moderate size even far from the world origin.
    """
    import gpu

    tex_to_world = np.asarray(object_to_world, dtype=np.float64) @ resources.volume.unit_box_to_world()
    mvp = np.asarray(projection) @ np.asarray(view) @ tex_to_world
    offset, scale = resources.tf.normalisation
    shader = shader_for(variant_defines(settings, resources.tf))
    batch = _cube_batch(shader)
    shader.bind()
    shader.uniform_float("model_view_projection", _gpu_matrix(mvp))
    params = np.zeros(36, dtype=np.float32)
    # GLSL matrices are column-major: the transpose's rows are the columns.
    params[0:16] = np.linalg.inv(mvp).T.ravel()
    params[16:32] = tex_to_world.T.ravel()
    params[32:36] = (offset, scale, settings.step_length(resources.volume), settings.early_termination)
    ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", params.size, params))
    shader.uniform_block("params", ubo)
    shader.uniform_sampler("volume_tex", resources.volume_tex)
    shader.uniform_sampler("tf_lut", resources.lut_tex)
    # Back faces only: every pixel the box covers gets exactly one fragment,
    # also with the camera inside the box. A mirroring transform flips winding.
    mirrored = np.linalg.det(tex_to_world[:3, :3]) < 0
    gpu.state.face_culling_set("BACK" if mirrored else "FRONT")
    batch.draw(shader)
    gpu.state.face_culling_set("NONE")


def render_offscreen(
    resources: VolumeResources, camera: Camera, settings: PreviewSettings, object_to_world: np.ndarray | None = None
) -> np.ndarray:
    """Preview image (height, width, 4) float32, premultiplied RGBA over black, row 0 at the top."""
    import gpu

    if object_to_world is None:
        object_to_world = np.eye(4)
    offscreen = gpu.types.GPUOffScreen(camera.width, camera.height, format="RGBA32F")
    try:
        with offscreen.bind():
            framebuffer = gpu.state.active_framebuffer_get()
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.state.blend_set("NONE")
            gpu.state.depth_test_set("NONE")
            draw_volume(resources, object_to_world, camera.view_matrix, camera.projection, settings)
            pixels = framebuffer.read_color(0, 0, camera.width, camera.height, 4, 0, "FLOAT")
        pixels.dimensions = camera.width * camera.height * 4
        image = np.array(pixels, dtype=np.float32).reshape(camera.height, camera.width, 4)
    finally:
        offscreen.free()
    return np.ascontiguousarray(image[::-1])
