"""The GPU particle deposit: a compute shader, one invocation per particle,
scattering into images with float atomic adds (``imageAtomicAdd`` on R32F where
the driver has GL_NV_shader_atomic_float, else a compare-and-swap loop on the
float bits of R32UI images: float_atomics_supported).

Why a per-particle scatter: it needs no CPU preparation beyond the plan, where
slices as render targets pay primitive set-up per (particle, slice) sprite and a
gather over per-brick particle lists must build the lists on the CPU (the three
compared: docs/benchmarks.md, "How the GPU pass deposits").

Everything runs in voxel units (lengths in the level's smallest voxel side,
quantities scaled to at most 1) so any world units fit float32; the grids
come back in float32 world units. The GPU sees every grid with its axes
reversed (the shaders' x is the grid's k: centres, spacing and shapes go up
as zyx, and the kernel is radial), so the images hold the C-ordered
``[i, j, k]`` array and read back with no transposing float64 copy, the deposit
rows running along the images' rows. Particles
are uploaded in chunks of at most
``CHUNK`` per dispatch, quantities in groups of four.
"""

from __future__ import annotations

import numpy as np

from ..core.progress import run_steps
from ..core.sph_deposit import (
    MAX_BOX_H,
    POINT_MASS_FRACTION,
    DepositPlan,
    LevelBatch,
    ResampleReport,
    finish,
    report_for,
)
from ..core.sph_kernels import kernel
from . import dealt_dispatch
from .gpu_context import midshader_extensions_allowed
from .shader_library import compiled, row_texture, source
from .volume_fit import check_gpu_grid

TEX_WIDTH = 2048
GROUP = 64
CHUNK = TEX_WIDTH * 1024  # particles per dispatch (three RGBA32F textures of 32 MiB)
# Four images per dispatch. llvmpipe (Mesa 22.3) can lose 2-4 % of some particles'
# deposits with four images and not with one, deterministically (seen with point samples
# through the sub-point function and a branchy kernel); tests/gpu/test_gpu_sph.py (five
# quantities: a pass of four and one of one) guards this.
QUANTITIES_PER_PASS = 4
PROLONG_GROUP = 4
COARSE_PER_PASS = 4  # coarse levels added onto the fine grid in one pass

# Float image atomics: one add per voxel write where the compare-and-swap loop retries,
# the same sums (their timings: docs/benchmarks.md, "How the GPU pass deposits").
FLOAT_ATOMICS_EXTENSION = "GL_NV_shader_atomic_float"
_FLOAT_ATOMICS_PROBE = """
void main()
{
  imageAtomicAdd(probe, ivec3(0), 1.0);
}
"""

_float_atomics: dict = {}


def float_atomics_supported() -> bool:
    """Whether the deposit can add with imageAtomicAdd on R32F images (cached): the driver
    lists FLOAT_ATOMICS_EXTENSION and a shader enabling it compiles. Blender writes its own
    header before a shader's source, so the ``#extension`` line comes mid-shader, which
    some drivers refuse (gpu_context.midshader_extensions_allowed: Mesa's are not asked)."""
    if "answer" not in _float_atomics:
        import gpu

        answer = FLOAT_ATOMICS_EXTENSION in gpu.capabilities.extensions_get() and midshader_extensions_allowed()
        if answer:
            info = gpu.types.GPUShaderCreateInfo()
            info.image(0, "R32F", "FLOAT_3D", "probe", qualifiers={"READ", "WRITE"})
            info.local_group_size(1, 1, 1)
            info.compute_source(extension_line() + _FLOAT_ATOMICS_PROBE)
            try:
                gpu.shader.create_from_info(info)
            except Exception:  # the driver's refusal: the portable path
                answer = False
        _float_atomics["answer"] = answer
    return _float_atomics["answer"]


def extension_line() -> str:
    """The line enabling float image atomics (FLOAT_ATOMICS_EXTENSION), to go before a shader's source."""
    return f"#extension {FLOAT_ATOMICS_EXTENSION} : require\n"


# A deposited grid's image, by float_atomics: R32F, else R32UI holding float bits (texture
# format, shader image type, clear format and value).
_GRID_IMAGES = {True: ("R32F", "FLOAT_3D", "FLOAT", 0.0), False: ("R32UI", "UINT_3D", "UINT", 0)}


def _grid_image(info, slot: int, name: str, float_atomics: bool, qualifiers) -> None:
    """Declare a deposited grid's image in a shader's create info."""
    texture_format, image_type, _, _ = _GRID_IMAGES[float_atomics]
    info.image(slot, texture_format, image_type, name, qualifiers=qualifiers)


def deposit_shader(kernel_name: str, quantities: int, float_atomics: bool):
    """The compiled deposit shader for a kernel, 1..4 quantities and a way to add (cached)."""
    variant = (kernel_name, quantities, float_atomics)
    return compiled("sph_deposit", variant, lambda: _deposit_info(*variant))


def _deposit_info(kernel_name: str, quantities: int, float_atomics: bool):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    info.sampler(0, "FLOAT_2D", "particle_tex")
    info.sampler(1, "FLOAT_2D", "sample_tex")
    info.sampler(2, "FLOAT_2D", "quantity_tex")
    for q in range(quantities):
        _grid_image(info, q, f"grid{q}", float_atomics, {"READ", "WRITE"})
    info.push_constant("INT", "particle_count")
    info.push_constant("IVEC3", "grid_shape")
    info.push_constant("VEC3", "spacing")
    info.push_constant("FLOAT", "voxel_volume")
    info.define("TEX_WIDTH", str(TEX_WIDTH))
    info.define("NQ", str(quantities))
    info.define("POINT_MASS_FRACTION", repr(POINT_MASS_FRACTION))
    info.define(f"KERNEL_{kernel_name.upper()}", "1")
    info.define("KERNEL_NORM", repr(float(kernel(kernel_name).norm)))
    info.define("BOX_ROW", str(int(4 * MAX_BOX_H) + 3))
    info.define("FLOAT_ATOMICS", str(int(float_atomics)))
    info.local_group_size(GROUP, 1, 1)
    dealt_dispatch.declare(info)
    extension = extension_line() if float_atomics else ""
    info.compute_source(
        extension
        + source("sph_kernels.glsl")
        + _tail_function(kernel_name)
        + source("dealt_lib.glsl")
        + source("sph_deposit_comp.glsl")
    )
    return info


def _tail_function(kernel_name: str) -> str:
    """GLSL ``float kernel_tail(float u)`` for 0 <= u <= 2: the polynomials of
    Kernel.tail_pieces with their coefficients as literals, every piece evaluated and the
    right one selected (no branch, no table look-up in the deposit loops)."""
    lines = ["float kernel_tail(float u)", "{", "  float value = 0.0, s, p;"]
    for _, b, coef in reversed(kernel(kernel_name).tail_pieces):
        lines.append(f"  s = {b!r} - u;")
        lines.append(f"  p = {float(coef[-1]):.9e};")
        lines += [f"  p = p * s + {float(c):.9e};" for c in coef[-2::-1]]
        lines.append(f"  value = u < {b!r} ? p : value;")
    return "\n".join([*lines, "  return value;", "}", ""])


def _rows(count: int) -> np.ndarray:
    """Zeroed (TEX_WIDTH * rows, 4) float32 for ``count`` texels, filled in place, so the
    upload needs no padded copy."""
    height = max(1, -(-count // TEX_WIDTH))
    return np.zeros((height * TEX_WIDTH, 4), dtype=np.float32)


def prolong_shader(levels: int, fine: bool, add: bool, float_levels: bool):
    """The shader that adds 1..COARSE_PER_PASS deposited coarse levels (and the fine one)
    onto the fine grid in one pass (cached per variant; float_levels: the deposited
    grids are R32F, else R32UI float bits)."""
    variant = (levels, fine, add, float_levels)
    return compiled("sph_prolong", variant, lambda: _prolong_info(*variant))


def _prolong_info(levels: int, fine: bool, add: bool, float_levels: bool):
    import gpu

    info = gpu.types.GPUShaderCreateInfo()
    for slot in range(levels):
        _grid_image(info, slot, f"level{slot}", float_levels, {"READ"})
    info.image(levels, "R32F", "FLOAT_3D", "dst", qualifiers={"READ", "WRITE"} if add else {"WRITE"})
    if fine:
        _grid_image(info, levels + 1, "fine", float_levels, {"READ"})
    info.push_constant("IVEC3", "fine_shape")
    info.push_constant("FLOAT", "fine_scale")  # of the fine image (FINE) or of dst (ADD): never both
    for slot in range(levels):
        info.push_constant("IVEC4", f"shape{slot}")  # the level's shape and ratio (w)
    info.push_constant("VEC4", "scales")  # each level's to world units
    info.define("LEVELS", str(levels))
    info.define("FINE", str(int(fine)))
    info.define("ADD", str(int(add)))
    info.define("FLOAT_LEVELS", str(int(float_levels)))
    info.local_group_size(PROLONG_GROUP, PROLONG_GROUP, PROLONG_GROUP)
    info.compute_source(source("sph_prolong_comp.glsl"))
    return info


def _read_floats(texture, shape) -> np.ndarray:
    """(nx, ny, nz) float32 of a 3D R32F texture holding the grid axes reversed."""
    return np.asarray(texture.read(), dtype=np.float32).reshape(shape)


def _read_float_bits(texture, shape) -> np.ndarray:
    """(nx, ny, nz) float32 of a 3D R32UI image holding float bits, the grid axes reversed."""
    return np.asarray(texture.read(), dtype=np.uint32).view(np.float32).reshape(shape)


def _scaled(grid: np.ndarray, scale: float) -> np.ndarray:
    """grid * scale, in place where the read-back buffer allows it."""
    if grid.flags.writeable:
        grid *= np.float32(scale)
        return grid
    return grid * np.float32(scale)


class GPUDeposit:
    """Every level's grids kept on the GPU while chunks of particles are added, then
    added onto the fine grid on the GPU: only the fine result is read back.

    Per level and quantity an image in voxel units (R32F with float atomics, else R32UI:
    see deposit_shader); the level's scale to world units is scale_q / unit^3.
    ``float_atomics``: None picks float_atomics_supported(); False is the portable path.
    """

    def __init__(self, plan: DepositPlan, float_atomics: bool | None = None):
        self.plan = plan
        self.float_atomics = float_atomics_supported() if float_atomics is None else bool(float_atomics)
        self.images: dict = {}
        self.scales: dict = {}
        for batch in plan.levels:
            scale = np.abs(batch.quantities).max(axis=0) if batch.count else np.ones(len(plan.quantity_names))
            scale[scale == 0] = 1.0
            self.scales[batch.level] = scale
        self.point_masses = 0

    def _images_of(self, batch: LevelBatch) -> list:
        import gpu

        if batch.level not in self.images:
            shape = tuple(int(n) for n in batch.grid.shape)
            images = []
            texture_format, _, clear_format, zero = _GRID_IMAGES[self.float_atomics]
            for _ in self.plan.quantity_names:
                tex = gpu.types.GPUTexture(shape[::-1], format=texture_format)
                tex.clear(format=clear_format, value=(zero,))
                images.append(tex)
            self.images[batch.level] = images
        return self.images[batch.level]

    def add(self, batch: LevelBatch) -> None:
        """Deposit (part of) one level's particles."""

        g = batch.grid
        spacing = np.asarray(g.spacing, dtype=np.float64)
        unit = spacing.min()
        rel = spacing / unit
        shape = tuple(int(n) for n in g.shape)
        images = self._images_of(batch)
        scale = self.scales[batch.level]
        n = batch.count
        particle_rows = _rows(n)
        particle_rows[:n, :3] = batch.centre[:, ::-1]
        particle_rows[:n, 3] = batch.h
        particle_rows[:n, 3] /= unit
        sample_rows = _rows(n)
        sample_rows[:n, 0] = batch.subsamples
        sample_rows[:n, 1] = batch.explicit
        particle_tex, sample_tex = row_texture(particle_rows, TEX_WIDTH), row_texture(sample_rows, TEX_WIDTH)
        nq = len(images)
        for q0 in range(0, nq, QUANTITIES_PER_PASS):
            group = list(range(q0, min(nq, q0 + QUANTITIES_PER_PASS)))
            shader = deposit_shader(self.plan.settings.kernel, len(group), self.float_atomics)
            quantity_rows = _rows(n)
            quantity_rows[:n, : len(group)] = batch.quantities[:, group] / scale[group]
            quantity_tex = row_texture(quantity_rows, TEX_WIDTH)  # held until the dispatch ran: the shader samples it
            shader.bind()
            shader.uniform_sampler("particle_tex", particle_tex)
            shader.uniform_sampler("sample_tex", sample_tex)
            shader.uniform_sampler("quantity_tex", quantity_tex)
            for slot, q in enumerate(group):
                shader.image(f"grid{slot}", images[q])
            shader.uniform_int("particle_count", batch.count)
            shader.uniform_int("grid_shape", shape[::-1])
            shader.uniform_float("spacing", tuple(float(v) for v in rel[::-1]))
            shader.uniform_float("voxel_volume", float(np.prod(rel)))
            dealt_dispatch.dispatch(shader, TEX_WIDTH // GROUP, -(-batch.count // TEX_WIDTH))
        self.point_masses += int(np.count_nonzero(batch.h <= 0))

    def _world_scale(self, level: int, q: int) -> float:
        """The factor from level ``level``'s image of quantity q to world units."""
        unit = float(np.min(self.plan.grid.level(level).spacing))
        return float(self.scales[level][q] / unit**3)

    def resolve(self) -> list[np.ndarray]:
        """Per quantity a (*fine shape) float32 world-unit grid: every level added onto the fine one.

        The fine level alone reads back as it is (scaled on the CPU, in place); coarse
        levels are added in passes of up to COARSE_PER_PASS, the first of which also
        takes the fine level, so the fine grid is written once or twice, not once a level
        (a 256^3 grid: 2M invocations a pass). With float atomics the fine level's R32F
        image is the one added to (no second image to allocate: 64 MB at 256^3)."""
        import gpu

        fine = self.plan.grid
        shape = tuple(int(n) for n in fine.shape)
        groups = [-(-n // (2 * PROLONG_GROUP)) for n in shape[::-1]]  # an invocation per 2^3 fine voxels
        coarse = sorted(level for level in self.images if level > 0)
        out = []
        for q in range(len(self.plan.quantity_names)):
            fine_image = self.images[0][q] if 0 in self.images else None
            fine_scale = self._world_scale(0, q) if fine_image is not None else 0.0
            if not coarse:
                if fine_image is None:
                    out.append(np.zeros(shape, dtype=np.float32))
                    continue
                grid = (_read_floats if self.float_atomics else _read_float_bits)(fine_image, shape)
                out.append(_scaled(grid, fine_scale))
                continue
            in_place = self.float_atomics and fine_image is not None
            dst = fine_image if in_place else gpu.types.GPUTexture(shape[::-1], format="R32F")
            for first in range(0, len(coarse), COARSE_PER_PASS):
                group = coarse[first : first + COARSE_PER_PASS]
                with_fine = first == 0 and fine_image is not None and not in_place
                add = first > 0 or in_place
                shader = prolong_shader(len(group), with_fine, add, float_levels=self.float_atomics)
                shader.bind()
                shader.image("dst", dst)
                if with_fine:
                    shader.image("fine", fine_image)
                if with_fine or add:  # (compiled out of the variant with neither)
                    # The scale of what the fine image holds, or of dst when added to: the
                    # fine level's in the first pass (dst is the fine image in place), else 1.
                    shader.uniform_float("fine_scale", fine_scale if first == 0 else 1.0)
                shader.uniform_int("fine_shape", shape[::-1])
                for slot, level in enumerate(group):
                    shader.image(f"level{slot}", self.images[level][q])
                    coarse_shape = tuple(int(n) for n in fine.level(level).shape[::-1])
                    shader.uniform_int(f"shape{slot}", (*coarse_shape, 2**level))
                scales = [self._world_scale(level, q) for level in group]
                shader.uniform_float("scales", (*scales, *[0.0] * (4 - len(scales))))
                gpu.compute.dispatch(shader, *groups)
            out.append(_read_floats(dst, shape))
        return out


def resample_gpu_steps(plan: DepositPlan, chunk: int = CHUNK, float_atomics: bool | None = None):
    """The GPU pass as steps: yields (done, total) after each chunk; returns (grids, report)."""
    check_gpu_grid(plan.grid.shape)
    deposit = GPUDeposit(plan, float_atomics)
    total = sum(b.count for b in plan.levels)
    done = 0
    for batch in plan.levels:
        for start in range(0, batch.count, chunk):
            stop = min(batch.count, start + chunk)
            deposit.add(batch.part(start, stop))
            done += stop - start
            yield done, total
    combined = deposit.resolve()
    report = report_for(plan, combined, deposit.point_masses)
    how = f"float image atomics ({FLOAT_ATOMICS_EXTENSION})" if deposit.float_atomics else "compare-and-swap"
    report.notes.append(f"the GPU deposit added with {how}")
    return finish(plan, combined), report


def resample_gpu(plan: DepositPlan, float_atomics: bool | None = None) -> tuple[dict, ResampleReport]:
    """The GPU pass over every level, added up on the GPU; normalisation as the CPU reference."""
    return run_steps(resample_gpu_steps(plan, float_atomics=float_atomics))
