"""The CPU reference deposit: mass conservation, uniform fields, hard cases (bpy-free)."""

import numpy as np
import pytest

from tolerances import (
    FLOAT32_ROUNDING_REL,
    SPH_CELL_INTEGRAL_CENTROID_VOXELS,
    SPH_CELL_INTEGRALS_L1_NARROW,
    SPH_CELL_INTEGRALS_L1_WIDE,
    SPH_CELL_INTEGRALS_VS_SUB_POINTS,
    SPH_CENTROID_VOXELS,
    SPH_MASS_REL,
    SPH_PARTICLE_MASS_ANALYTIC,
    SPH_PARTICLE_MASS_EXPLICIT,
    SPH_SHEPARD_CONSTANT_REL,
    SPH_SUB_POINTS_CENTROID_VOXELS,
    SPH_UNIFORM_INTERIOR_REL,
)
from volviz.core.errors import VolVizError
from volviz.core.particles import Particles
from volviz.core.sph_deposit import DepositSettings, plan_deposit, resample_cpu
from volviz.core.sph_grid import make_grid, support_bounds
from volviz.core.sph_kernels import KERNELS


def _resample(particles, fields=("density",), settings=None, voxel=0.1, bounds=None):
    settings = settings or DepositSettings()
    lo, hi = bounds if bounds is not None else support_bounds(particles)
    grid = make_grid(lo, hi, voxel_size=voxel)
    grids, report = resample_cpu(plan_deposit(particles, grid, list(fields), settings))
    return grids, report, grid


@pytest.mark.parametrize("kernel_name", list(KERNELS))
def test_total_mass_is_conserved_for_any_mix_of_h(kernel_name):
    rng = np.random.default_rng(11)
    n = 300
    voxel = 0.05
    h = voxel * np.exp(rng.uniform(np.log(0.1), np.log(20), n))  # 0.1 .. 20 voxels
    p = Particles(rng.uniform(0, 1, (n, 3)), rng.uniform(0.1, 2, n), h)
    grids, report, _ = _resample(p, settings=DepositSettings(kernel=kernel_name), voxel=voxel)
    assert report.outside == 0
    assert abs(report.mass_on_grid / report.total_mass - 1) < SPH_MASS_REL
    assert set(report.per_level) - {0}, "the mix should use coarse levels too"
    assert np.all(np.isfinite(grids["density"])) and grids["density"].min() >= 0


@pytest.mark.parametrize("h_voxels", [0.0, 0.05, 0.3, 0.7, 1.0, 2.9, 3.5, 9.0, 20.0])
@pytest.mark.parametrize(
    "subsamples, box_h, level_h", [(1, 0.0, 2.0), (4, 0.0, 2.0), (2, 1.0, 1.0), (2, 4.0, 0.5), (1, 1.0, float("inf"))]
)
def test_each_particle_deposits_its_own_mass(h_voxels, subsamples, box_h, level_h):
    """Per particle, not just in total: a total hides particles that deposit nothing or 7x (peers.md)."""
    rng = np.random.default_rng(int(h_voxels * 100) + subsamples + int(10 * box_h))
    voxel = 0.1
    for _ in range(3):
        p = Particles(rng.uniform(-1, 1, (1, 3)), [2.5], [h_voxels * voxel])
        lo, hi = support_bounds(p)
        bounds = (lo - 3 * voxel, hi + 3 * voxel)
        settings = DepositSettings(subsamples=subsamples, box_h=box_h, level_h=level_h)
        grid = make_grid(bounds[0], bounds[1], voxel_size=voxel)
        plan = plan_deposit(p, grid, ["density"], settings)
        grids, report = resample_cpu(plan)
        mass = grids["density"].sum(dtype=np.float64) * grid.voxel_volume
        (batch,) = plan.levels
        exact = batch.explicit[0] or batch.subsamples[0] == 0  # an explicit sum, or cell integrals
        # On a coarse level, a coarse cell that straddles the fine grid's edge loses the part of
        # its prolongation beyond it (here up to 1e-5 of the mass): the analytic tolerance.
        exact &= batch.level == 0
        tol = SPH_PARTICLE_MASS_EXPLICIT if exact else SPH_PARTICLE_MASS_ANALYTIC
        assert abs(mass / 2.5 - 1) < tol + FLOAT32_ROUNDING_REL, (h_voxels, mass)  # + float32 storage of the grid


def test_point_mass_lands_in_the_voxel_that_holds_it():
    voxel = 0.1
    p = Particles([[0.234, 0.517, 0.961]], [1.0], [0.0])
    grids, report, grid = _resample(p, voxel=voxel, bounds=(np.zeros(3), np.ones(3)))
    (where,) = np.argwhere(grids["density"] > 0)
    assert tuple(where) == (2, 5, 9)
    assert report.point_masses == 1
    assert grids["density"].sum() * grid.voxel_volume == pytest.approx(1.0, rel=FLOAT32_ROUNDING_REL)


def _lattice(n=14, dp=0.1, h_over_dp=2.0, rho=3.0, value=2.75):
    axis = (np.arange(n) + 0.5) * dp
    pos = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    m = rho * dp**3
    count = len(pos)
    return Particles(
        pos, np.full(count, m), np.full(count, h_over_dp * dp), np.full(count, rho), {"T": np.full(count, value)}
    )


def test_uniform_lattice_is_reproduced_in_the_interior():
    p = _lattice()
    grids, _, grid = _resample(p, fields=("density", "T"), voxel=0.05, bounds=(np.zeros(3), np.full(3, 1.4)))
    interior = (slice(10, 18),) * 3  # > 2h = 0.4 from every edge
    assert np.max(np.abs(grids["density"][interior] / 3.0 - 1)) < SPH_UNIFORM_INTERIOR_REL
    assert np.max(np.abs(grids["T"][interior] / 2.75 - 1)) < SPH_UNIFORM_INTERIOR_REL


def test_shepard_normalised_constant_is_exact_wherever_there_is_weight_and_zero_elsewhere():
    p = _lattice(n=6)
    settings = DepositSettings(normalize=True)
    grids, _, _ = _resample(p, fields=("T",), settings=settings, voxel=0.05, bounds=(np.full(3, -1.0), np.full(3, 2.0)))
    t = grids["T"]
    assert np.all(np.isfinite(t))
    filled = t > 0
    assert filled.sum() > 1000 and (~filled).sum() > 1000
    assert np.max(np.abs(t[filled] / 2.75 - 1)) < SPH_SHEPARD_CONSTANT_REL + 1e-7  # float32 grid


def test_particles_outside_the_bounds_are_counted_and_left_out():
    pos = np.array([[0.5, 0.5, 0.5], [5.0, 5.0, 5.0], [-3.0, 0.5, 0.5]])
    p = Particles(pos, [1.0, 1.0, 1.0], [0.05, 0.05, 0.05])
    grids, report, grid = _resample(p, bounds=(np.zeros(3), np.ones(3)))
    assert report.outside == 2
    assert report.mass_on_grid == pytest.approx(1.0, rel=FLOAT32_ROUNDING_REL)
    assert "2 particles lie outside" in report.notes[0]


def test_duplicates_zero_mass_and_a_huge_h_stay_finite():
    pos = np.array([[0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0.2, 0.3, 0.4], [0.6, 0.6, 0.6]])
    h = np.array([0.1, 0.1, 0.1, 50.0])  # the last: h far larger than the domain
    p = Particles(pos, [1.0, 1.0, 0.0, 1.0], h, [1.0, 1.0, 1.0, 1.0], {"T": [1.0, 2.0, 3.0, 4.0]})
    for normalize in (False, True):
        grids, report, grid = _resample(
            p, fields=("density", "T"), settings=DepositSettings(normalize=normalize), bounds=(np.zeros(3), np.ones(3))
        )
        for values in grids.values():
            assert np.all(np.isfinite(values))
        big = 1.0 * KERNELS["cubic"](0.0, 50.0)  # the huge particle is nearly constant over the box
        assert report.mass_on_grid == pytest.approx(2.0 + big, rel=SPH_MASS_REL)


def test_anisotropic_voxels_conserve_mass():
    rng = np.random.default_rng(5)
    p = Particles(rng.uniform(0, 1, (200, 3)), np.ones(200), rng.uniform(0.02, 0.3, 200))
    grids, report, grid = _resample(p, voxel=(0.05, 0.1, 0.025))
    assert grid.spacing == (0.05, 0.1, 0.025)
    assert abs(report.mass_on_grid / report.total_mass - 1) < SPH_MASS_REL


@pytest.mark.parametrize(
    "change, element",
    [
        (lambda a: a["pos"].__setitem__((7, 1), np.nan), "positions of particle 7"),
        (lambda a: a["m"].__setitem__(3, np.inf), "mass of particle 3"),
        (lambda a: a["h"].__setitem__(5, np.nan), "smoothing length of particle 5"),
        (lambda a: a["T"].__setitem__(9, -np.inf), "field 'T' of particle 9"),
        (lambda a: a["h"].__setitem__(2, -1.0), "smoothing length of particle 2"),
        (lambda a: a["rho"].__setitem__(4, 0.0), "density of particle 4"),
    ],
)
def test_bad_values_name_the_particle_and_the_quantity(change, element):
    rng = np.random.default_rng(0)
    arrays = {"pos": rng.random((20, 3)), "m": np.ones(20), "h": np.full(20, 0.1), "rho": np.ones(20), "T": np.ones(20)}
    change(arrays)
    with pytest.raises(VolVizError) as err:
        Particles(arrays["pos"], arrays["m"], arrays["h"], arrays["rho"], {"T": arrays["T"]}, path="snap.csv")
    assert err.value.path == "snap.csv" and err.value.element == element


def test_no_particles_is_a_clear_error():
    with pytest.raises(VolVizError, match="holds no particles"):
        Particles(np.zeros((0, 3)), np.zeros(0))


def test_unknown_field_is_a_clear_error():
    p = _lattice(n=2)
    with pytest.raises(VolVizError, match="no field 'pressure'"):
        _resample(p, fields=("pressure",))


def test_resolution_means_voxels_along_the_longest_side():
    grid = make_grid(np.zeros(3), np.array([2.0, 1.0, 0.5]), resolution=64)
    assert grid.shape == (64, 32, 16) and grid.spacing == (2 / 64,) * 3
    assert grid.origin == pytest.approx((1 / 64, 1 / 64, 1 / 64))


def _centroid_error(h_voxels, subsamples=2, voxel=0.1, box_h=DepositSettings.box_h):
    """(3,) centroid of the deposited mass minus the particle's position, in voxels."""
    centre = np.array([0.3127, -0.2051, 0.0833])
    p = Particles([centre], [1.0], [h_voxels * voxel])
    lo, hi = support_bounds(p)
    settings = DepositSettings(subsamples=subsamples, box_h=box_h)
    grids, report, grid = _resample(p, settings=settings, voxel=voxel, bounds=(lo - 2 * voxel, hi + 2.37 * voxel))
    rho = grids["density"].astype(np.float64)
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in grid.shape], indexing="ij"), axis=-1)
    world = grid.index_to_world[:3, 3] + ijk * np.asarray(grid.spacing)
    centroid = (world * rho[..., None]).sum(axis=(0, 1, 2)) / rho.sum()
    return (centroid - centre) / voxel


@pytest.mark.parametrize("h_voxels", [2.5, 5.0, 11.0, 23.0])
def test_deposit_is_centred_on_the_particle_on_every_level(h_voxels):
    """The mass centroid sits at the particle: catches half-voxel shifts of the coarse levels."""
    assert np.all(np.abs(_centroid_error(h_voxels)) < SPH_CENTROID_VOXELS)


def test_sub_voxel_particles_alias_less_with_more_sub_points():
    """Point sampling a particle of h = 0.6 voxel moves its centroid by a fraction of a voxel;
    sub-points (the midpoint rule of the exact cell integral) shrink that."""
    errors = {s: np.abs(_centroid_error(0.6, s, box_h=0.0)).max() for s in (1, 2)}
    assert errors[2] < errors[1] and errors[2] < SPH_SUB_POINTS_CENTROID_VOXELS, errors
    box = np.abs(_centroid_error(0.6)).max()  # the separable cell integral (the default below a voxel)
    assert box < errors[2] and box < SPH_CELL_INTEGRAL_CENTROID_VOXELS, (box, errors)


def _cell_integrals(centre, h, kernel_name, spacing, extent, points=24):
    """Oracle: the kernel's integral over each voxel round(centre) +- extent (voxel indices),
    by a points^3 midpoint rule in float64, as a fraction of the particle's mass."""
    k = KERNELS[kernel_name]
    t = (np.arange(points) + 0.5) / points - 0.5
    base = np.rint(centre)
    axes = [np.arange(-extent, extent + 1) + base[a] for a in range(3)]
    out = np.zeros((2 * extent + 1,) * 3)
    for a, i in enumerate(axes[0]):
        for b, j in enumerate(axes[1]):
            dz = (axes[2][:, None] + t - centre[2]).ravel() * spacing[2]
            x, y, z = np.meshgrid((i + t - centre[0]) * spacing[0], (j + t - centre[1]) * spacing[1], dz, indexing="ij")
            w = k(np.sqrt(x * x + y * y + z * z), h).reshape(points, points, len(axes[2]), points)
            out[a, b] = w.mean(axis=(0, 1, 3)) * np.prod(spacing)
    return out


@pytest.mark.parametrize(
    "h_voxels, tolerance",
    [
        (0.15, SPH_CELL_INTEGRALS_L1_NARROW),
        (0.4, SPH_CELL_INTEGRALS_L1_NARROW),
        (0.7, SPH_CELL_INTEGRALS_L1_WIDE),
        (0.95, SPH_CELL_INTEGRALS_L1_WIDE),
    ],
)
@pytest.mark.parametrize("kernel_name", ["cubic", "wendland_c2"])
def test_particles_below_a_voxel_deposit_their_cell_integrals(h_voxels, tolerance, kernel_name):
    """The separable cell integral against the radial kernel's cell integrals (L1 over the
    voxels, as a fraction of the particle's mass); 2^3 sub-points are far worse there."""
    rng = np.random.default_rng(int(h_voxels * 1000))
    voxel = 0.1
    for _ in range(3):
        centre = rng.uniform(-0.5, 0.5, 3)
        p = Particles([centre * voxel], [1.0], [h_voxels * voxel])
        bounds = (np.full(3, -0.8), np.full(3, 0.8))
        errors = {}
        for name, settings in {
            "box": DepositSettings(kernel=kernel_name),
            "sub-points": DepositSettings(kernel=kernel_name, box_h=0.0, subsamples=2),
        }.items():
            grids, report, grid = _resample(p, settings=settings, voxel=voxel, bounds=bounds)
            mass = grids["density"].astype(np.float64) * grid.voxel_volume
            index = (centre * voxel - np.asarray(grid.origin)) / voxel  # the particle in voxel indices
            at = np.rint(index).astype(int)
            window = mass[at[0] - 3 : at[0] + 4, at[1] - 3 : at[1] + 4, at[2] - 3 : at[2] + 4]
            truth = _cell_integrals(index, h_voxels, kernel_name, (1.0, 1.0, 1.0), 3)
            errors[name] = np.abs(window - truth).sum()
        assert errors["box"] < tolerance, errors
        if h_voxels >= 0.4:  # (below, both are mostly the voxel that holds the particle)
            assert errors["box"] < SPH_CELL_INTEGRALS_VS_SUB_POINTS * errors["sub-points"], errors


@pytest.mark.parametrize(
    "h_voxels, positions, tolerance", [(5.5, 1, 0.02), (11.0, 1, 0.02), (4.5, 12, 0.03), (9.0, 12, 0.03)]
)
def test_coarse_levels_keep_the_kernels_spread(h_voxels, positions, tolerance):
    """A particle deposited on a coarse level and prolonged has the kernel's own second
    moment along each axis (h^2 var_W, analytic), not that plus the prolongation's blur
    (+30 % at h = 5.5 voxels). h = 5.5 and 11 sample the shrunk kernel at coarse voxel
    centres (exact at any position); h = 4.5 and 9 deposit coarse cell integrals, whose
    spread matches on average over where the particle lies (one position: up to 11 % off)."""
    rng = np.random.default_rng(int(h_voxels * 10))
    voxel = 0.1
    grid = make_grid(np.full(3, -3.2), np.full(3, 3.2), voxel_size=voxel)
    expected = (h_voxels * voxel) ** 2 * KERNELS["cubic"].axis_variance
    ratios = []
    for _ in range(positions):
        centre = rng.uniform(-0.6, 0.6, 3)
        settings = DepositSettings(level_h=1.0)  # h between 1 and 2 coarse voxels: both deposit kinds there
        plan = plan_deposit(Particles([centre], [1.0], [h_voxels * voxel]), grid, ["density"], settings)
        assert plan.levels[0].level >= 2
        rho = resample_cpu(plan)[0]["density"].astype(np.float64)
        for a in range(3):
            axis = grid.origin[a] + np.arange(grid.shape[a]) * voxel
            profile = rho.sum(axis=tuple(b for b in range(3) if b != a))
            ratios.append((profile * (axis - centre[a]) ** 2).sum() / profile.sum() / expected)
    assert abs(np.mean(ratios) - 1) < tolerance, ratios
