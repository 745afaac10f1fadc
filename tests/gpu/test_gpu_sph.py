"""The GPU deposit (compute shader on the headless GPU) against the CPU reference, both
ways the deposit adds: float image atomics and the portable compare-and-swap loop."""

import zlib

import numpy as np
import pytest

from tolerances import (
    FLOAT32_ROUNDING_REL,
    SPH_GLSL_KERNEL_REL,
    SPH_GPU_VS_CPU_REL,
    SPH_GPU_VS_CPU_SHEPARD_REL,
    SPH_MASS_REL,
)


@pytest.fixture(autouse=True, params=[True, False], ids=["float-atomics", "compare-and-swap"])
def float_atomics(request, addon, gpu_info, monkeypatch):
    """Every test of this file runs with each way of adding (the cached answer replaced)."""
    deposit = addon.gpu_shaders.sph_deposit
    if request.param and not deposit.float_atomics_supported():
        pytest.skip("the driver has no float image atomics")
    monkeypatch.setitem(deposit._float_atomics, "answer", request.param)
    return request.param


def test_llvmpipe_adds_with_float_atomics(addon, gpu_info, float_atomics):
    """Mesa's llvmpipe has GL_NV_shader_atomic_float and init_gpu lets a shader enable it
    after Blender's header: the faster path is the one taken here (not skipped unseen),
    and the report says which one ran."""
    deposit = addon.gpu_shaders.sph_deposit
    if "llvmpipe" in gpu_info.renderer:
        cached = deposit._float_atomics.pop("answer")
        assert deposit.float_atomics_supported()  # asked afresh
        deposit._float_atomics["answer"] = cached
    core = addon.core
    p = _particles(core, n=50)
    grid = core.sph_grid.make_grid(*core.sph_grid.support_bounds(p), voxel_size=1 / 16)
    plan = core.sph_deposit.plan_deposit(p, grid, ["density"], core.sph_deposit.DepositSettings())
    _, report = deposit.resample_gpu(plan)
    assert any(("float image atomics" in n) == float_atomics for n in report.notes if "GPU deposit" in n)


def _particles(core, n=1500, seed=4, h_range=(0.05, 12.0), voxel=1 / 32):
    rng = np.random.default_rng(seed)
    h = voxel * np.exp(rng.uniform(np.log(h_range[0]), np.log(h_range[1]), n))
    fields = {"T": rng.uniform(1, 2, n), "v": rng.normal(size=(n, 3))}
    return core.particles.Particles(
        rng.uniform(0, 1, (n, 3)), rng.uniform(0.5, 1.5, n), h, rng.uniform(0.5, 2, n), fields
    )


def _both(addon, particles, fields, settings, voxel):
    core = addon.core
    lo, hi = core.sph_grid.support_bounds(particles)
    grid = core.sph_grid.make_grid(lo, hi, voxel_size=voxel)
    plan = core.sph_deposit.plan_deposit(particles, grid, list(fields), settings)
    cpu, cpu_report = core.sph_deposit.resample_cpu(plan)
    gpu, gpu_report = addon.gpu_shaders.sph_deposit.resample_gpu(plan)
    return cpu, gpu, cpu_report, gpu_report, plan


def _assert_close(cpu, gpu, normalized=(), particles=None):
    for name in cpu:
        # A Shepard-normalised field is a weighted mean of the particles' values: its scale is theirs.
        scale = np.abs(particles.field_values(name)).max() if name in normalized else np.abs(cpu[name]).max()
        assert scale > 0
        diff = np.abs(gpu[name].astype(np.float64) - cpu[name]).max() / scale
        tol = SPH_GPU_VS_CPU_SHEPARD_REL if name in normalized else SPH_GPU_VS_CPU_REL
        assert diff < tol, (name, diff)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("kernel_name", ["cubic", "quintic", "wendland_c2", "wendland_c4", "wendland_c6"])
def test_gpu_matches_cpu_for_every_kernel(addon, gpu_info, kernel_name, seed):
    core = addon.core
    p = _particles(core, n=600, seed=zlib.crc32(kernel_name.encode()) + seed)
    settings = core.sph_deposit.DepositSettings(kernel=kernel_name)
    cpu, gpu, cr, gr, plan = _both(addon, p, ["density"], settings, 1 / 32)
    assert len(plan.levels) >= 2  # fine and coarse levels both exercised
    _assert_close(cpu, gpu)
    assert abs(gr.mass_on_grid / gr.total_mass - 1) < SPH_MASS_REL


@pytest.mark.parametrize("normalize", [False, True])
def test_gpu_matches_cpu_for_fields_subsamples_and_anisotropic_voxels(addon, gpu_info, normalize):
    core = addon.core
    p = _particles(core, n=1200, h_range=(0.02, 6.0))
    settings = core.sph_deposit.DepositSettings(normalize=normalize, subsamples=4)
    fields = ["density", "T", "v", "v_x", "v_z"]  # 5 + weight quantities: two passes of four
    cpu, gpu, *_ = _both(addon, p, fields, settings, (1 / 32, 1 / 20, 1 / 45))
    _assert_close(cpu, gpu, fields[1:] if normalize else (), p)
    for values in gpu.values():
        assert np.all(np.isfinite(values))


def test_gpu_handles_extreme_units_and_point_masses(addon, gpu_info):
    """Astrophysical SI: positions ~1e20 m, masses ~1e30 kg; h = 0 particles are point masses."""
    core = addon.core
    rng = np.random.default_rng(9)
    n = 400
    scale = 3e20
    h = rng.uniform(0.01, 0.1, n) * scale
    h[:25] = 0.0
    p = core.particles.Particles(rng.uniform(0, 1, (n, 3)) * scale, np.full(n, 2e30), h)
    cpu, gpu, cr, gr, _ = _both(addon, p, ["density"], core.sph_deposit.DepositSettings(), scale / 40)
    _assert_close(cpu, gpu)
    assert gr.point_masses == 25 and cr.point_masses >= 25
    assert abs(gr.mass_on_grid / gr.total_mass - 1) < SPH_MASS_REL


def test_glsl_kernels_match_numpy_point_by_point(addon, gpu_info):
    """One well-resolved particle (analytic normalisation, no sub-points): the grid is m W(r)."""
    core = addon.core
    for name, kernel in core.sph_kernels.KERNELS.items():
        p = core.particles.Particles([[0.013, -0.021, 0.007]], [1.0], [0.35])
        grid = core.sph_grid.make_grid(np.full(3, -0.8), np.full(3, 0.8), voxel_size=0.1)
        settings = core.sph_deposit.DepositSettings(kernel=name, level_h=float("inf"), subsamples=1)
        plan = core.sph_deposit.plan_deposit(p, grid, ["density"], settings)
        assert not plan.levels[0].explicit[0]
        gpu, _ = addon.gpu_shaders.sph_deposit.resample_gpu(plan)
        ijk = np.stack(np.meshgrid(*[np.arange(n) for n in grid.shape], indexing="ij"), axis=-1)
        world = np.asarray(grid.origin) + ijk * 0.1
        expected = kernel(np.linalg.norm(world - p.positions[0], axis=-1), 0.35)
        np.testing.assert_allclose(
            gpu["density"], expected, rtol=0, atol=SPH_GLSL_KERNEL_REL * expected.max(), err_msg=name
        )


@pytest.mark.parametrize("smallest_h", [0.3, 6.0])  # with and without a fine level
def test_gpu_adds_many_coarse_levels_in_passes(addon, gpu_info, smallest_h):
    """Five and more coarse levels (more than one prolongation pass of four), one of them a
    single coarse voxel; with smallest_h = 6 no particle stays on the fine level."""
    core = addon.core
    rng = np.random.default_rng(21)
    n, voxel = 400, 1 / 32
    h = voxel * np.exp(rng.uniform(np.log(smallest_h), np.log(70.0), n))
    p = core.particles.Particles(rng.uniform(0, 1, (n, 3)), rng.uniform(0.5, 1.5, n), h)
    grid = core.sph_grid.make_grid(np.zeros(3), np.ones(3), voxel_size=voxel)
    plan = core.sph_deposit.plan_deposit(p, grid, ["density"], core.sph_deposit.DepositSettings(level_h=1.0))
    levels = [b.level for b in plan.levels]
    assert len([lv for lv in levels if lv > 0]) >= 5 and (0 in levels) == (smallest_h < 1)
    cpu, _ = core.sph_deposit.resample_cpu(plan)
    gpu, _ = addon.gpu_shaders.sph_deposit.resample_gpu(plan)
    _assert_close(cpu, gpu)


def test_a_tiny_particle_on_a_voxel_face_splits_its_mass_in_half(addon, gpu_info):
    """Cell integrals of a particle far below a voxel: all of it in the voxel that holds it, or
    half in each when it sits on the face between two (x = 0 is a face), never a lost or
    doubled particle; GPU and CPU alike."""
    core = addon.core
    grid = core.sph_grid.make_grid(np.full(3, -0.4), np.full(3, 0.4), voxel_size=0.1)
    p = core.particles.Particles([[0.0, 0.031, -0.012], [0.0, 0.0, 0.0]], [1.0, 2.0], [1e-7, 1e-7])
    plan = core.sph_deposit.plan_deposit(p, grid, ["density"], core.sph_deposit.DepositSettings())
    assert np.all(plan.levels[0].subsamples == core.sph_deposit.BOX)
    for grids, _ in (core.sph_deposit.resample_cpu(plan), addon.gpu_shaders.sph_deposit.resample_gpu(plan)):
        mass = grids["density"].astype(np.float64) * grid.voxel_volume
        assert mass.sum() == pytest.approx(3.0, rel=FLOAT32_ROUNDING_REL)
        nonzero = sorted(round(float(v), 6) for v in mass[mass > 0])
        # The second sits on a corner: 2/8 in each of 8 voxels, two of which also hold the first's halves.
        assert nonzero == [0.25] * 6 + [0.75] * 2, nonzero
