"""SPH kernels: normalisation, support, and the lattice-sum claim behind analytic normalisation."""

import numpy as np
import pytest
from scipy.integrate import quad

from tolerances import (
    FLOAT64_ROUNDING_ABS,
    KERNEL_INTEGRAL_ABS,
    SPH_KERNEL_MONOTONE_SLACK,
    SPH_KERNEL_TAIL_ABS,
    SPH_LATTICE_SUM_ABS,
)
from volviz.core.sph_kernels import KERNELS, SUPPORT, kernel


@pytest.mark.parametrize("name", list(KERNELS))
@pytest.mark.parametrize("h", [0.37, 1.0, 5.0])
def test_kernel_integrates_to_one_in_3d(name, h):
    w = kernel(name)
    breaks = [h * b for b in (2.0 / 3.0, 1.0, 4.0 / 3.0)]  # the pieces of M4 and rescaled M6
    value, _ = quad(lambda r: 4 * np.pi * r * r * float(w(r, h)), 0, SUPPORT * h, points=breaks, epsabs=1e-13)
    assert abs(value - 1.0) < KERNEL_INTEGRAL_ABS


@pytest.mark.parametrize("name", list(KERNELS))
def test_kernel_has_compact_support_2h_and_is_positive_inside(name):
    w = kernel(name)
    q = np.linspace(0, 3, 3001)
    values = w.of_q(q)
    assert np.all(values[q >= SUPPORT] == 0)
    assert np.all(values[q < SUPPORT - 1e-3] > 0)
    assert np.all(np.diff(values) <= SPH_KERNEL_MONOTONE_SLACK)  # non-increasing


@pytest.mark.parametrize("name", list(KERNELS))
def test_lattice_sum_is_within_1e4_of_one_above_lattice_h(name):
    """What lets the deposit use the analytic normalisation for particles with h >= lattice_h voxels."""
    w = kernel(name)
    rng = np.random.default_rng(3)
    worst = 0.0
    for h in (w.lattice_h, 1.3 * w.lattice_h, 2.0 * w.lattice_h):
        for _ in range(12):
            c = rng.random(3)
            r = int(np.ceil(SUPPORT * h)) + 1
            axis = np.arange(-r, r + 1)
            x, y, z = np.meshgrid(axis - c[0], axis - c[1], axis - c[2], indexing="ij")
            worst = max(worst, abs(float(w(np.sqrt(x * x + y * y + z * z), h).sum()) - 1.0))
    assert worst < SPH_LATTICE_SUM_ABS


def test_unknown_kernel_is_a_clear_error():
    from volviz.core.errors import VolVizError

    with pytest.raises(VolVizError, match="unknown kernel 'gauss'"):
        kernel("gauss")


@pytest.mark.parametrize("name", list(KERNELS))
def test_marginal_tail_is_the_mass_of_the_kernel_beyond_a_plane(name):
    """Kernel.tail(u): the mass of W (h = 1) in x > u, by nested quadrature of the 3D kernel."""
    w = kernel(name)

    def slab_density(x):  # the kernel integrated over the plane at x, in polar coordinates
        kinks = [np.sqrt(b * b - x * x) for b in w.breaks if b > abs(x)]  # where f changes piece
        return quad(
            lambda r: 2 * np.pi * r * float(w.of_q(np.hypot(x, r))), 0, SUPPORT, points=kinks, epsabs=1e-14, limit=200
        )[0]

    for u in (0.0, 0.05, 0.3, 2.0 / 3.0, 0.9, 1.0, 1.25, 4.0 / 3.0, 1.7, 1.95):
        expected = quad(slab_density, u, SUPPORT, epsabs=1e-13, limit=200)[0]
        assert abs(float(w.tail(u)) - expected) < SPH_KERNEL_TAIL_ABS, (u, float(w.tail(u)), expected)
    assert float(w.tail(SUPPORT)) == 0.0 and float(w.tail(5.0)) == 0.0
    # Intervals: the shares of consecutive cells sum to 1 (the deposit's mass conservation).
    edges = np.linspace(-2.3, 2.1, 12) + 0.017
    shares = np.diff(w.cdf(edges))
    assert np.all(shares >= 0) and abs(shares.sum() - 1.0) < FLOAT64_ROUNDING_ABS
