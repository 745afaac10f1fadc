"""The GPU particle deposit: a compute shader, one invocation per particle,
scattering into R32UI images with compare-and-swap float adds.

Measured on llvmpipe (2 cores) against the two other GPU formulations the
issue names, on 1M clumpy particles at 128^3 (see the note in the README):
slices as render targets with one point sprite per (particle, slice) pay
~0.25-1 us of primitive set-up per sprite; a gather over per-brick particle
lists spends seconds building the lists on the CPU. The per-particle
scatter was the fastest and needs no CPU preparation beyond the plan.

Everything runs in voxel units (lengths in the level's smallest voxel side,
quantities scaled to at most 1) so any world units fit float32; the grids
come back in float64 world units. Particles are uploaded in chunks of at most
``CHUNK`` per dispatch, quantities in groups of four.
"""

from __future__ import annotations

import numpy as np

from ..addon.sph_deposit import POINT_MASS_FRACTION, DepositPlan, LevelBatch, ResampleReport, resample_steps, run_steps
from ..addon.sph_kernels import kernel
from .raymarch import _source

TEX_WIDTH = 2048
GROUP = 64
CHUNK = TEX_WIDTH * 1024  # particles per dispatch (three RGBA32F textures of 32 MiB)
# Four images per dispatch. An earlier shader (point samples through the sub-point
# function, a branchy kernel) lost 2-4 % of some particles' deposits on llvmpipe (Mesa
# 22.3) with four images and not with one, deterministically; tests/test_gpu_sph.py
# (five quantities: a pass of four and one of one) guards this.
QUANTITIES_PER_PASS = 4

_shaders: dict = {}


def deposit_shader(kernel_name: str, quantities: int):
    """The compiled deposit shader for a kernel and 1..4 quantities (cached)."""
    import gpu

    key = (kernel_name, quantities)
    shader = _shaders.get(key)
    if shader is not None:
        return shader
    info = gpu.types.GPUShaderCreateInfo()
    info.sampler(0, "FLOAT_2D", "particle_tex")
    info.sampler(1, "FLOAT_2D", "sample_tex")
    info.sampler(2, "FLOAT_2D", "quantity_tex")
    for q in range(quantities):
        info.image(q, "R32UI", "UINT_3D", f"grid{q}", qualifiers={"READ", "WRITE"})
    info.push_constant("INT", "particle_count")
    info.push_constant("IVEC3", "grid_shape")
    info.push_constant("VEC3", "spacing")
    info.push_constant("FLOAT", "voxel_volume")
    info.define("TEX_WIDTH", str(TEX_WIDTH))
    info.define("NQ", str(quantities))
    info.define("POINT_MASS_FRACTION", repr(POINT_MASS_FRACTION))
    info.define(f"KERNEL_{kernel_name.upper()}", "1")
    info.define("KERNEL_NORM", repr(float(kernel(kernel_name).norm)))
    info.local_group_size(GROUP, 1, 1)
    info.compute_source(_source("sph_kernels.glsl") + _source("sph_deposit_comp.glsl"))
    shader = gpu.shader.create_from_info(info)
    _shaders[key] = shader
    return shader


def _texture(rows: np.ndarray):
    """A TEX_WIDTH-wide RGBA32F texture holding (n, 4) rows, row-major."""
    import gpu

    height = max(1, -(-len(rows) // TEX_WIDTH))
    data = np.zeros((height * TEX_WIDTH, 4), dtype=np.float32)
    data[: len(rows)] = rows
    return gpu.types.GPUTexture(
        (TEX_WIDTH, height), format="RGBA32F", data=gpu.types.Buffer("FLOAT", data.size, data.ravel())
    )


def _read_grid(texture, shape) -> np.ndarray:
    """(nx, ny, nz) float32 from an R32UI image holding float bits (x fastest on the GPU)."""
    flat = np.asarray(texture.read(), dtype=np.uint32).reshape(-1)
    return flat.view(np.float32).reshape(shape[2], shape[1], shape[0]).transpose(2, 1, 0)


def deposit_level_gpu(batch: LevelBatch, kernel_name: str) -> tuple[np.ndarray, int]:
    """(Q, *shape) float64 grids of one level in world units, and the point masses (h = 0)
    (the GPU counterpart of ``sph_deposit.deposit_level_cpu``)."""
    import gpu

    g = batch.grid
    spacing = np.asarray(g.spacing, dtype=np.float64)
    unit = spacing.min()
    rel = spacing / unit
    shape = tuple(int(n) for n in g.shape)
    nq = batch.quantities.shape[1]
    scale = np.abs(batch.quantities).max(axis=0)
    scale[scale == 0] = 1.0
    out = np.zeros((nq, *shape))
    particle_rows = np.empty((batch.count, 4), dtype=np.float32)
    particle_rows[:, :3] = batch.centre
    particle_rows[:, 3] = batch.h / unit
    sample_rows = np.zeros((batch.count, 4), dtype=np.float32)
    sample_rows[:, 0] = batch.subsamples
    sample_rows[:, 1] = batch.explicit
    for q0 in range(0, nq, QUANTITIES_PER_PASS):
        group = list(range(q0, min(nq, q0 + QUANTITIES_PER_PASS)))
        shader = deposit_shader(kernel_name, len(group))
        grids = []
        for _ in group:
            tex = gpu.types.GPUTexture(shape, format="R32UI")
            tex.clear(format="UINT", value=(0,))
            grids.append(tex)
        for start in range(0, batch.count, CHUNK):
            stop = min(batch.count, start + CHUNK)
            quantity_rows = np.zeros((stop - start, 4), dtype=np.float32)
            quantity_rows[:, : len(group)] = batch.quantities[start:stop, group] / scale[group]
            textures = [_texture(particle_rows[start:stop]), _texture(sample_rows[start:stop]), _texture(quantity_rows)]
            shader.bind()
            for name, tex in zip(("particle_tex", "sample_tex", "quantity_tex"), textures, strict=True):
                shader.uniform_sampler(name, tex)
            for q, tex in enumerate(grids):
                shader.image(f"grid{q}", tex)
            shader.uniform_int("particle_count", stop - start)
            shader.uniform_int("grid_shape", shape)
            shader.uniform_float("spacing", tuple(float(v) for v in rel))
            shader.uniform_float("voxel_volume", float(np.prod(rel)))
            rows = -(-(stop - start) // TEX_WIDTH)
            gpu.compute.dispatch(shader, TEX_WIDTH // GROUP, rows, 1)
        for q, tex in zip(group, grids, strict=True):
            out[q] = _read_grid(tex, shape) * (scale[q] / unit**3)
    return out, int(np.count_nonzero(batch.h <= 0))


def resample_gpu(plan: DepositPlan) -> tuple[dict, ResampleReport]:
    """The GPU pass over every level; prolongation and normalisation as the CPU reference."""
    return run_steps(resample_steps(plan, deposit_level_gpu, CHUNK))
