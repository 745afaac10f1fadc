"""SPH vector fields resampled as mass-weighted means (core/sph_deposit.py's vector requests)."""

import numpy as np
import pytest

from tolerances import SPH_VECTOR_JITTERED_INTERIOR, SPH_VECTOR_LATTICE_INTERIOR, SPH_VECTOR_ROTATION_BY_H
from volviz.core.errors import VolVizError
from volviz.core.particles import Particles
from volviz.core.sph_deposit import DepositSettings, plan_deposit, resample_cpu, vector_components, vector_request
from volviz.core.sph_grid import make_grid

OMEGA = np.array([0.3, -0.5, 1.0])
CENTRE = np.full(3, 0.8)


def _rotating_lattice(jitter=0.0, n=16, dp=0.1, rho=2.0, seed=1):
    axis = (np.arange(n) + 0.5) * dp
    pos = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    pos = pos + np.random.default_rng(seed).uniform(-jitter, jitter, pos.shape) * dp
    count = len(pos)
    velocity = np.cross(OMEGA, pos - CENTRE)
    h = 2 * dp
    return Particles(pos, np.full(count, rho * dp**3), np.full(count, h), None, {"velocity": velocity}), h


def _resampled_rotation(particles, settings):
    grid = make_grid(np.zeros(3), np.full(3, 1.6), voxel_size=0.05)
    grids, _ = resample_cpu(plan_deposit(particles, grid, ["density", vector_request("velocity")], settings))
    field = np.stack([grids[c] for c in vector_components("velocity")], axis=-1)
    ijk = np.stack(np.meshgrid(*[np.arange(k) for k in grid.shape], indexing="ij"), axis=-1)
    exact = np.cross(OMEGA, np.asarray(grid.origin) + ijk * np.asarray(grid.spacing) - CENTRE)
    return field, exact, grids["density"]


@pytest.mark.parametrize("settings", [DepositSettings(), DepositSettings(level_h=np.inf)], ids=["levels", "fine"])
@pytest.mark.parametrize(
    "jitter, interior_bound", [(0.0, SPH_VECTOR_LATTICE_INTERIOR), (0.3, SPH_VECTOR_JITTERED_INTERIOR)]
)
def test_a_rigid_rotation_resamples_to_the_rotation_field(settings, jitter, interior_bound):
    particles, h = _rotating_lattice(jitter)
    field, exact, density = _resampled_rotation(particles, settings)
    error = np.linalg.norm(field - exact, axis=-1) / (np.linalg.norm(OMEGA) * h)
    has_mass = density > 0
    assert has_mass.mean() > 0.9
    assert error[has_mass].max() < SPH_VECTOR_ROTATION_BY_H
    inside = (slice(10, 22),) * 3  # more than 2h from the particles' edge
    assert error[inside].max() < interior_bound


def test_the_mean_is_mass_weighted_not_volume_weighted():
    """Two particles on one spot: the mean is (m1 v1 + m2 v2) / (m1 + m2) whatever their densities."""
    pos = np.zeros((2, 3))
    v = np.array([[1.0, 0, 0], [0, 4.0, 0]])
    particles = Particles(pos, [1.0, 3.0], [0.3, 0.3], [1.0, 100.0], {"velocity": v})
    grid = make_grid(np.full(3, -0.5), np.full(3, 0.5), voxel_size=0.1)
    grids, _ = resample_cpu(plan_deposit(particles, grid, [vector_request("velocity")], DepositSettings()))
    mean = np.stack([grids[c] for c in vector_components("velocity")], axis=-1)
    centre = tuple(n // 2 for n in grid.shape)
    np.testing.assert_allclose(mean[centre], [0.25, 3.0, 0.0], rtol=1e-6)


def test_a_scalar_or_missing_vector_is_a_clear_error():
    particles, _ = _rotating_lattice(n=4)
    grid = make_grid(np.zeros(3), np.ones(3), voxel_size=0.1)
    with pytest.raises(VolVizError, match=r"no vector field 'speed' \(vectors: velocity\)"):
        plan_deposit(particles, grid, [vector_request("speed")], DepositSettings())
    with pytest.raises(VolVizError, match="both as a component and as part of the vector"):
        plan_deposit(particles, grid, ["velocity_x", vector_request("velocity")], DepositSettings())
