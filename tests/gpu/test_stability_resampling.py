"""Hard cases for resampling (the stability list, SPH and FE part), each named
after what it would break, with its bound; CPU reference and GPU pass alike.

Other hard cases of the same list live beside the code they guard: duplicate particles,
zero masses and h = 50x the domain (test_core_sph_resample), point masses and SI units
on the GPU (test_gpu_sph), inverted, collapsed and zero-volume cells (test_core_scan_convert).
"""

from __future__ import annotations

import numpy as np
import pytest

import volviz.core as core
import volviz.core.fe_mesh  # noqa: F401  (core.fe_mesh for the helpers)
from fe_meshes import fe_mesh, jittered_hexes
from tolerances import (
    FE_GPU_VS_CPU_REL,
    FLOAT32_ROUNDING_ABS,
    FLOAT32_ROUNDING_REL,
    SPH_COINCIDENT_REL,
    SPH_EMPTY_VOXEL_ABS,
    SPH_SHEPARD_RANGE_REL,
)
from volviz.core.particles import Particles
from volviz.core.scan_convert import plan_scan, scan_convert_cpu
from volviz.core.sph_deposit import DepositSettings, plan_deposit, resample_cpu
from volviz.core.sph_grid import make_grid

pytestmark = pytest.mark.gpu


def _sph_both(addon, particles, fields, settings, grid):
    plan = plan_deposit(particles, grid, list(fields), settings)
    cpu, cpu_report = resample_cpu(plan)
    gpu, gpu_report = addon.gpu_shaders.sph_deposit.resample_gpu(plan)
    return (cpu, cpu_report), (gpu, gpu_report)


@pytest.mark.parametrize("min_weight", [0.0, 0.05])
def test_shepard_weights_near_zero_give_zero_not_nan(addon, gpu_info, min_weight):
    # Two particles whose Shepard weights m/rho W are ~1e-38 (below float32's normal range
    # on the grid) and one ordinary particle. Bound: the normalised field is finite
    # everywhere, 0 where the weight is below the guard (or float32's smallest normal
    # number when the guard is off), and a weighted mean of the particles' values (within
    # [1, 7]) elsewhere.
    pos = np.array([[0.3, 0.5, 0.5], [0.32, 0.5, 0.5], [0.7, 0.5, 0.5]])
    masses = np.array([1e-40, 1e-40, 1.0])
    rho = np.array([1.0, 1.0, 1.0])
    p = Particles(pos, masses, np.full(3, 0.05), rho, {"T": [1.0, 3.0, 7.0]})
    grid = make_grid(np.zeros(3), np.ones(3), voxel_size=0.02)
    for grids, _ in _sph_both(addon, p, ("density", "T"), DepositSettings(normalize=True, min_weight=min_weight), grid):
        t = grids["T"]
        assert np.all(np.isfinite(t)) and np.all(np.isfinite(grids["density"]))
        assert np.all((t == 0) | ((t >= 1 - SPH_SHEPARD_RANGE_REL) & (t <= 7 + SPH_SHEPARD_RANGE_REL)))
        assert np.any(np.isclose(t, 7.0, rtol=SPH_SHEPARD_RANGE_REL))  # the ordinary particle's own value


def test_every_particle_with_h_zero_is_a_point_mass(addon, gpu_info):
    # h = 0 for all: no kernel to evaluate (W would divide by h^3). Bound: each particle's
    # whole mass in the voxel that holds it (relative 1e-6), nothing anywhere else.
    rng = np.random.default_rng(4)
    pos = rng.uniform(0.05, 0.95, (50, 3))
    masses = rng.uniform(0.5, 2.0, 50)
    p = Particles(pos, masses, np.zeros(50))
    grid = make_grid(np.zeros(3), np.ones(3), voxel_size=0.1)
    expected = np.zeros(grid.shape)
    np.add.at(expected, tuple(np.floor(grid.to_index(pos) + 0.5).astype(int).T), masses / grid.voxel_volume)
    for grids, report in _sph_both(addon, p, ("density",), DepositSettings(), grid):
        np.testing.assert_allclose(grids["density"], expected, rtol=FLOAT32_ROUNDING_REL, atol=SPH_EMPTY_VOXEL_ABS)
        assert report.mass_on_grid == pytest.approx(masses.sum(), rel=FLOAT32_ROUNDING_REL)


def test_a_thousand_coincident_particles_are_one_particle_a_thousand_times(addon, gpu_info):
    # Coincident particles (zero distance between them: a naive neighbour estimate divides
    # by it). Bound: the density is 1000x that of one particle and their Shepard mean is the
    # mean of their values, to relative 1e-4 (1000 float32 additions on the GPU: 1000 x 6e-8).
    values = np.linspace(1.0, 2.0, 1000)
    crowd = Particles(np.full((1000, 3), 0.5), np.full(1000, 1e-3), np.full(1000, 0.1), np.ones(1000), {"T": values})
    one = Particles(np.full((1, 3), 0.5), [1e-3], [0.1], [1.0], {"T": [1.5]})
    grid = make_grid(np.zeros(3), np.ones(3), voxel_size=0.05)
    settings = DepositSettings(normalize=True)
    for (crowd_grids, _), (one_grids, _) in zip(
        _sph_both(addon, crowd, ("density", "T"), settings, grid),
        _sph_both(addon, one, ("density", "T"), settings, grid),
        strict=True,
    ):
        np.testing.assert_allclose(
            crowd_grids["density"], 1000 * one_grids["density"], rtol=SPH_COINCIDENT_REL, atol=SPH_EMPTY_VOXEL_ABS
        )
        filled = one_grids["T"] > 0
        np.testing.assert_allclose(crowd_grids["T"][filled], values.mean(), rtol=SPH_COINCIDENT_REL)


@pytest.mark.parametrize("squash", ["sliver 1e-6", "sliver 1e-12", "corner 1e-7", "corner 1e-11"])
def test_cells_with_near_zero_jacobians_stay_bounded(addon, gpu_info, squash):
    # One hexahedron among ordinary cells whose Jacobian nearly vanishes: squashed to a
    # sliver of relative thickness eps (its whole Jacobian ~eps), or with one top corner
    # moved to within eps of its neighbour (the Jacobian ~eps at that corner, where Newton's
    # steps are nearly singular). Bound: never NaN; every value a convex combination of
    # node values (trilinear weights are, inside a cell), so within the nodes' [min, max];
    # CPU and GPU agree (1e-5).
    kind, eps = squash.split()
    eps = float(eps)
    points, hexes = jittered_hexes(n=4, jitter=0.0)
    points = points.copy()
    cell = hexes[21]  # an interior cell
    d = 0.25
    if kind == "sliver":
        points[cell[[4, 5, 6, 7]], 2] = points[cell[[0, 1, 2, 3]], 2] + eps * d
    else:
        points[cell[6]] = points[cell[7]] + (eps * d, 0.0, 0.0)
    f = np.sin(4 * points[:, 0]) + points[:, 1] * points[:, 2]
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": f})
    grid = make_grid(np.zeros(3), np.ones(3), resolution=20)
    plan = plan_scan(mesh, grid, ["f"])
    cpu, cpu_active, _ = scan_convert_cpu(plan)
    gpu, gpu_active, _ = addon.gpu_shaders.scan_convert.scan_convert_gpu(plan)
    for values, active in ((cpu["f"], cpu_active), (gpu["f"], gpu_active)):
        assert np.all(np.isfinite(values))
        assert (
            values[active].min() >= f.min() - FLOAT32_ROUNDING_ABS
            and values[active].max() <= f.max() + FLOAT32_ROUNDING_ABS
        )
    assert np.array_equal(cpu_active, gpu_active)
    assert np.abs(cpu["f"] - gpu["f"]).max() < FE_GPU_VS_CPU_REL
