"""Streamlines on the GPU (``streamlines_comp.glsl``): every seed an invocation, the CPU
reference's scheme (``core.streamlines``: RK4, step doubling or a fixed step, the same ends)
in float32, the field read trilinearly from an RGBA32F 3D texture as the reference reads it.
Seeds go in dispatches of at most ``rows_per_dispatch`` (one image row each, ``max_steps + 1``
points wide), each a progress step and a point to cancel at."""

from __future__ import annotations

import numpy as np

from ..core.errors import VolVizError
from ..core.streamlines import END_REASONS, Streamline, StreamlineSettings
from .shader_library import compiled, float_texture, row_texture, source
from .uniform_block import Member, UniformBlock

GROUP = 64  # invocations of a work group (one seed each)
SEED_WIDTH = 1024  # seeds per row of the seed texture
MAX_WIDTH = 16384  # llvmpipe's largest 2D texture side: max_steps + 1 points a row at most
DISPATCH_BYTES = 256 << 20  # the points and speeds images of one dispatch


# The pass's parameters (the shader's ``params``): a uniform block, as push constants hold 128
# bytes on some GPUs.
STREAMLINE_PARAMS = UniformBlock(
    "StreamlineParams",
    (
        Member("world_to_index", "mat4"),
        Member("index_to_world", "mat4"),
        Member("settings", "vec4", comment="tolerance, first step, max step, min step (world lengths)"),
        Member("limits", "vec4", comment="max length, min speed, max steps, unused"),
    ),
)


# The smallest tolerance the float32 pass honours, in float32 epsilons of the grid's world
# extent: below it the error estimate is rounding (measured: 256^3, tolerance 1e-9 of a unit
# box ended 0.22 voxels off the orbit, 1e-6 0.03; the CPU reference is float64).
TOLERANCE_FLOOR_EPSILONS = 8.0


def why_not_gpu(field, settings: StreamlineSettings) -> str | None:
    """Why these settings need the CPU reference (None: the GPU pass holds them)."""
    if settings.max_steps + 1 > MAX_WIDTH:
        return f"more than {MAX_WIDTH - 1} steps a line"
    extent = float(np.linalg.norm(field.index_to_world[:3, :3] @ (np.asarray(field.shape) - 1.0)))
    floor = TOLERANCE_FLOOR_EPSILONS * float(np.finfo(np.float32).eps) * extent
    if not settings.fixed and settings.tolerance < floor:
        return f"tolerance {settings.tolerance:g} below float32's {floor:.2g} for this grid"
    return None


def streamline_shader(fixed: bool):
    return compiled("streamlines", (fixed,), lambda: _info(fixed))


def _info(fixed: bool):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.typedef_source(STREAMLINE_PARAMS.glsl())
    info.uniform_buf(0, "StreamlineParams", "params")
    info.push_constant("INT", "seed_count")
    info.push_constant("INT", "seed_offset")
    info.sampler(0, "FLOAT_3D", "field_tex")
    info.sampler(1, "FLOAT_2D", "seed_tex")
    info.image(0, "RGBA32F", "FLOAT_2D", "points_img", qualifiers={"WRITE"})
    info.image(1, "R32F", "FLOAT_2D", "speed_img", qualifiers={"WRITE"})
    info.image(2, "RGBA32F", "FLOAT_2D", "ends_img", qualifiers={"WRITE"})
    info.define("SEED_WIDTH", str(SEED_WIDTH))
    if fixed:
        info.define("FIXED", "1")
    info.local_group_size(GROUP, 1, 1)
    info.compute_source(source("streamlines_comp.glsl"))
    return info


def field_texture(field):
    """The vector grid as an RGBA32F 3D texture, axes reversed (w unused)."""
    rgba = np.zeros((*field.shape, 4), np.float32)
    rgba[..., :3] = field.data
    return float_texture(field.shape[::-1], "RGBA32F", rgba)


def rows_per_dispatch(max_steps: int) -> int:
    return max(1, min(8192, DISPATCH_BYTES // ((max_steps + 1) * 20)))


def trace_gpu_steps(field, seeds, settings: StreamlineSettings | None = None):
    """``core.streamlines.trace_steps`` on the GPU: yields ("trace", seeds done, seeds), returns
    the lines (world points, float32 precision)."""
    import gpu

    settings = settings or StreamlineSettings()
    seeds = np.atleast_2d(np.asarray(seeds, dtype=np.float64))
    if seeds.ndim != 2 or seeds.shape[1] != 3 or not np.all(np.isfinite(seeds)):
        raise VolVizError(f"seeds are (N, 3) finite world points, got shape {seeds.shape}", element="streamlines")
    width = settings.max_steps + 1
    if width > MAX_WIDTH:
        raise VolVizError(f"the GPU pass keeps at most {MAX_WIDTH - 1} steps a line, asked {settings.max_steps}",
                          element="streamlines")  # fmt: skip
    index_to_world = field.index_to_world
    world_to_index = np.linalg.inv(index_to_world)
    field_tex = field_texture(field)
    seed_rows = np.zeros((len(seeds), 4), np.float32)
    seed_rows[:, :3] = seeds
    seed_tex = row_texture(seed_rows, SEED_WIDTH)
    shader = streamline_shader(settings.fixed)
    rows = rows_per_dispatch(settings.max_steps)
    max_length = float(min(settings.max_length, np.finfo(np.float32).max))
    params = STREAMLINE_PARAMS.zeros()
    STREAMLINE_PARAMS.member(params, "world_to_index")[:] = world_to_index.T.ravel()
    STREAMLINE_PARAMS.member(params, "index_to_world")[:] = index_to_world.T.ravel()
    STREAMLINE_PARAMS.member(params, "settings")[:] = (settings.tolerance, settings.step, settings.max_step,
                                                       settings.min_step)  # fmt: skip
    STREAMLINE_PARAMS.member(params, "limits")[:] = (max_length, settings.min_speed, float(settings.max_steps), 0.0)
    ubo = gpu.types.GPUUniformBuf(gpu.types.Buffer("FLOAT", params.size, params))
    lines = []
    yield "trace", 0, len(seeds)
    for offset in range(0, len(seeds), rows):
        count = min(rows, len(seeds) - offset)
        points_img = gpu.types.GPUTexture((width, count), format="RGBA32F")
        speed_img = gpu.types.GPUTexture((width, count), format="R32F")
        ends_img = gpu.types.GPUTexture((count, 1), format="RGBA32F")
        shader.bind()
        shader.uniform_block("params", ubo)
        shader.uniform_int("seed_count", len(seeds))
        shader.uniform_int("seed_offset", offset)
        shader.uniform_sampler("field_tex", field_tex)
        shader.uniform_sampler("seed_tex", seed_tex)
        shader.image("points_img", points_img)
        shader.image("speed_img", speed_img)
        shader.image("ends_img", ends_img)
        gpu.compute.dispatch(shader, -(-count // GROUP), 1, 1)
        lines += _read_lines(points_img, speed_img, ends_img, count, width, index_to_world)
        yield "trace", offset + count, len(seeds)
    return lines


def _read_lines(points_img, speed_img, ends_img, count: int, width: int, index_to_world) -> list:
    ends = np.asarray(ends_img.read(), dtype=np.float32).reshape(count, 4)
    points = np.asarray(points_img.read(), dtype=np.float32).reshape(count, width, 4)
    speeds = np.asarray(speed_img.read(), dtype=np.float32).reshape(count, width)
    lines = []
    for k in range(count):
        n = int(ends[k, 0])
        q = points[k, :n, :3].astype(np.float64)
        world = q @ index_to_world[:3, :3].T + index_to_world[:3, 3]
        lines.append(Streamline(world, speeds[k, :n].astype(np.float64), points[k, :n, 3].astype(np.float64),
                                END_REASONS[int(ends[k, 1])]))  # fmt: skip
    return lines
