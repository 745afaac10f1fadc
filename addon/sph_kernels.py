"""SPH smoothing kernels in 3D, every one with compact support radius 2h.

``h`` is the smoothing length as the file stores it (Phantom / SWIFT
"SmoothingLength" convention for the cubic spline, support 2h). A kernel is
``W(r, h) = C / h^3 * f(q)`` with ``q = r / h``, ``f(q) = 0`` for ``q >= 2``
and ``C`` chosen so that the integral of W over 3D space is 1:

* ``cubic`` (M4, Monaghan & Lattanzio 1985): C = 1/pi,
  f = 1 - 3/2 q^2 + 3/4 q^3 (q < 1), 1/4 (2 - q)^3 (1 <= q < 2).
* ``quintic`` (M6): the usual form has support 3h'; it is rescaled so its
  support is 2h (h' = 2h/3, q' = 3q/2): C = (3/2)^3 / (120 pi),
  f = (3 - q')^5 - 6 (2 - q')^5 + 15 (1 - q')^5 (each term only where positive).
* ``wendland_c2`` / ``c4`` / ``c6`` (Wendland 1995, Dehnen & Aly 2012 with
  support radius H = 2h), t = 1 - q/2:
  C2: C = 21 / (16 pi), f = t^4 (1 + 2q);
  C4: C = 495 / (256 pi), f = t^6 (1 + 3q + 35/12 q^2);
  C6: C = 1365 / (512 pi), f = t^8 (1 + 4q + 25/4 q^2 + 4 q^3).

The same formulas are in ``gpu_shaders/sph_kernels.glsl`` (selected by a
``KERNEL_<NAME>`` define); the tests integrate each to 1 and compare the GLSL
with these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import VolVizError

SUPPORT = 2.0  # in units of h, for every kernel


def _cubic(q):
    return np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0))


def _quintic(q):
    s = 1.5 * q
    return (
        np.clip(3.0 - s, 0.0, None) ** 5
        - 6.0 * np.clip(2.0 - s, 0.0, None) ** 5
        + 15.0 * np.clip(1.0 - s, 0.0, None) ** 5
    )


def _wendland(power, poly):
    def f(q):
        t = np.clip(1.0 - 0.5 * q, 0.0, None)
        return t**power * poly(q)

    return f


@dataclass(frozen=True)
class Kernel:
    """One kernel: ``W(r, h) = norm / h^3 * shape(r / h)``.

    lattice_h : smallest h (in voxels) at which the sum of W over voxel
    centres times the voxel volume is within 1e-4 of 1 for any sub-voxel
    offset (measured by tests/test_core_sph_kernels.py); above it the
    per-particle normalisation may use the analytic value 1 instead of the
    explicit sum.
    """

    name: str
    norm: float
    shape: object
    lattice_h: float

    def __call__(self, r, h):
        """W(r, h) for arrays r >= 0 and h > 0 (same units), float64."""
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        return self.norm / h**3 * self.shape(r / h)

    def of_q(self, q):
        """C f(q): the kernel for h = 1."""
        return self.norm * self.shape(np.asarray(q, dtype=np.float64))


KERNELS = {
    k.name: k
    for k in (
        Kernel("cubic", 1.0 / math.pi, _cubic, 3.0),
        Kernel("quintic", 1.5**3 / (120.0 * math.pi), _quintic, 3.0),
        Kernel("wendland_c2", 21.0 / (16.0 * math.pi), _wendland(4, lambda q: 1.0 + 2.0 * q), 3.0),
        Kernel(
            "wendland_c4", 495.0 / (256.0 * math.pi), _wendland(6, lambda q: 1.0 + 3.0 * q + 35.0 / 12.0 * q**2), 3.0
        ),
        Kernel(
            "wendland_c6",
            1365.0 / (512.0 * math.pi),
            _wendland(8, lambda q: 1.0 + 4.0 * q + 6.25 * q**2 + 4.0 * q**3),
            2.5,
        ),
    )
}
DEFAULT_KERNEL = "cubic"


def kernel(name: str) -> Kernel:
    if name not in KERNELS:
        raise VolVizError(f"unknown kernel {name!r} (known: {', '.join(KERNELS)})", element="kernel")
    return KERNELS[name]
