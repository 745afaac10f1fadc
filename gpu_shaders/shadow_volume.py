"""The lit preview's light-transmittance (shadow) volumes, computed on the GPU in two
compute passes (``shadow_volume_comp.glsl``): the mean extinction of each shadow voxel, then
from every shadow voxel a march towards each light through it, and sums along the box's axes
towards its faces for the world's light.

Marching costs (shadow voxels) x (lights) x (steps to the box's face): O(n^4) for an n^3
shadow grid, on a texture of n^3 floats (in cache) rather than the data's. Slicing along the
half angle (Kniss et al.) sweeps the volume once per light, O(n^3), but only for a light and
a view on the same side of the volume and with one resampling blur per slice; the grid here
is coarse (DEFAULT_SHADOW_RESOLUTION along the longest axis) and recomputed only when the
data, the TF, the clip or a light changes, so the exact march is the one built
(docs/benchmarks.md has the measured recompute times).
"""

from __future__ import annotations

import numpy as np

from ..core.lighting import MAX_LIGHTS, Lights, shadow_shape
from ..core.preview_settings import MAX_CLIP_PLANES
from ..core.transfer_function import LOG_FLOOR, LUT_SIZE
from .shader_library import compiled, source
from .uniform_block import Member, UniformBlock

GROUP = 4  # invocations per axis of a work group
MAX_SHADOW_STEPS = 1 << 12

# Both passes' parameters in one uniform block (the shaders' ``params``).
SHADOW_PARAMS = UniformBlock(
    "ShadowParams",
    (
        Member("tex_to_world", "mat4"),
        Member("world_to_tex", "mat4"),
        Member("value_step", "vec4", comment="TF offset, TF scale (of the texture's values), step (world), unused"),
        Member("light", "vec4", MAX_LIGHTS, "xyz a sun's travel direction or a point's position (world); w 1 point"),
        Member("clip", "vec4", MAX_CLIP_PLANES, "texture-space planes, n.p + d >= 0 kept"),
    ),
)

MAX_SUBSAMPLES = 8  # per axis, for the mean extinction of a shadow voxel


def sigma_shader(subsamples: int, clip_planes: int, log_scale: bool):
    """The first pass: each shadow voxel's mean extinction (cached per variant)."""
    variant = ("sigma", subsamples, clip_planes, log_scale)
    return compiled("shadow_volume", variant, lambda: _shadow_info(0, False, clip_planes, log_scale, subsamples))


def shadow_shader(lights: int, ambient: bool):
    """The second pass: transmittance towards the lights (and the box's faces)."""
    variant = ("shadow", lights, ambient)
    return compiled("shadow_volume", variant, lambda: _shadow_info(lights, ambient, 0, False, 0))


def _shadow_info(lights: int, ambient: bool, clip_planes: int, log_scale: bool, subsamples: int):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(SHADOW_PARAMS.glsl())
    info.uniform_buf(0, "ShadowParams", "params")
    if subsamples:
        info.define("SIGMA_PASS", "1")
        info.define("SUBSAMPLES", str(subsamples))
        info.sampler(0, "FLOAT_3D", "volume_tex")
        info.sampler(1, "FLOAT_1D", "tf_lut")
        info.image(0, "R32F", "FLOAT_3D", "sigma_img", qualifiers={"WRITE"})
    else:
        info.sampler(0, "FLOAT_3D", "sigma_tex")
        info.image(0, "RGBA32F", "FLOAT_3D", "shadow_img", qualifiers={"WRITE"})
    info.define("LIGHTS", str(lights))
    info.define("LUT_SIZE", str(LUT_SIZE))
    info.define("LOG_FLOOR", repr(LOG_FLOOR))
    info.define("MAX_SHADOW_STEPS", str(MAX_SHADOW_STEPS))
    if ambient:
        info.define("AMBIENT", "1")
        info.image(1, "RGBA32F", "FLOAT_3D", "ambient_pos", qualifiers={"WRITE"})
        info.image(2, "RGBA32F", "FLOAT_3D", "ambient_neg", qualifiers={"WRITE"})
    if clip_planes:
        info.define("CLIP_PLANES", str(clip_planes))
    if log_scale:
        info.define("LOG_SCALE", "1")
    info.local_group_size(GROUP, GROUP, GROUP)
    library = source("transfer_function_lib.glsl") if subsamples else ""  # the TF: the first pass's only
    info.compute_source(library + source("shadow_volume_comp.glsl"))
    return info


def compute_shadow_volume(
    volume_tex, lut_tex, shape, tex_to_world: np.ndarray, lights: Lights, normalisation, clip_planes_tex=(),
    log_scale: bool = False,
):  # fmt: skip
    """The RGBA32F 3D textures of optical depths (``shadow_shape(shape, lights.shadow_resolution)``,
    axes reversed): (shadow, ambient_pos, ambient_neg), shadow's channel l towards
    ``lights.lights[l]``; when the world lights the scene, ambient_pos's RGB towards the world's
    +x, +y, +z and ambient_neg's towards -x, -y, -z (else both None).

    tex_to_world : (4, 4) texture space to world (the object's matrix included);
    normalisation : the TF's (offset, scale) for the values ``volume_tex`` holds;
    clip_planes_tex : texture-space planes (n, d), n.q + d >= 0 kept; log_scale : the TF's."""
    import gpu

    grid = shadow_shape(shape, lights.shadow_resolution)
    params = SHADOW_PARAMS.zeros()
    SHADOW_PARAMS.member(params, "tex_to_world")[:] = tex_to_world.T.ravel()
    SHADOW_PARAMS.member(params, "world_to_tex")[:] = np.linalg.inv(tex_to_world).T.ravel()
    # The march's step: half a shadow voxel's shortest world edge.
    step_world = 0.5 * min(np.linalg.norm(tex_to_world[:3, a]) / grid[a] for a in range(3))
    SHADOW_PARAMS.member(params, "value_step")[:] = (*normalisation, step_world, 0.0)
    for k, light in enumerate(lights.lights):
        SHADOW_PARAMS.member(params, "light")[k] = (*light.vector, 1.0 if light.kind == "point" else 0.0)
    for k, plane in enumerate(clip_planes_tex):
        SHADOW_PARAMS.member(params, "clip")[k] = plane
    texture = gpu.types.GPUTexture(grid[::-1], format="RGBA32F")
    ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", params.size, params))
    groups = [-(-n // GROUP) for n in grid[::-1]]
    # Pass 1: the mean extinction, from enough points per cell to see every data voxel in it.
    subsamples = int(min(MAX_SUBSAMPLES, max(1, *(-(-a // b) for a, b in zip(shape, grid, strict=True)))))
    sigma = gpu.types.GPUTexture(grid[::-1], format="R32F")
    shader = sigma_shader(subsamples, len(clip_planes_tex), log_scale)
    shader.bind()
    shader.uniform_block("params", ubo)
    shader.uniform_sampler("volume_tex", volume_tex)
    shader.uniform_sampler("tf_lut", lut_tex)
    shader.image("sigma_img", sigma)
    gpu.compute.dispatch(shader, *groups)
    # Pass 2: the transmittances.
    shader = shadow_shader(len(lights.lights), lights.ambient)
    shader.bind()
    shader.uniform_block("params", ubo)
    shader.uniform_sampler("sigma_tex", sigma)
    shader.image("shadow_img", texture)
    ambient = (None, None)
    if lights.ambient:
        ambient = tuple(gpu.types.GPUTexture(grid[::-1], format="RGBA32F") for _ in range(2))
        shader.image("ambient_pos", ambient[0])
        shader.image("ambient_neg", ambient[1])
    gpu.compute.dispatch(shader, *groups)
    return (texture, *ambient)


def read_shadow_volume(texture, grid) -> np.ndarray:
    """The (ni, nj, nk, 4) transmittances a shadow texture of grid ``grid`` (``shadow_shape``)
    stands for (it holds their optical depths)."""
    return np.exp(-np.asarray(texture.read(), dtype=np.float32).reshape(*grid, 4))
