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

Marginal tail (for the box deposit of particles below a voxel,
``core/sph_deposit.py``): the kernel's 1D marginal, the mass of W in the
slab x > u h, is ``T(u) = int_u^2 g(v) dv`` with ``g(v) = 2 pi C int_|v|^2 f(q) q dq``
(T(0) = 1/2, T(2) = 0). It is a piecewise polynomial, built here exactly from
the kernel's pieces (``Kernel.tail_pieces``); the GPU pass evaluates the
same polynomials (``gpu_shaders/sph_deposit.py`` writes them into the shader).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.polynomial import Polynomial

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
    offset (checked by tests/core/test_sph_kernels.py); above it the
    per-particle normalisation may use the analytic value 1 instead of the
    explicit sum.
    """

    name: str
    norm: float
    shape: object
    lattice_h: float
    breaks: tuple = field(default=(0.0, 2.0))  # where f's polynomial pieces meet, in q
    degree: int = 3  # of f's pieces

    @cached_property
    def tail_pieces(self) -> tuple:
        """((a, b, coef), ...) over [0, 2]: T(u) = sum_j coef[j] (b - u)^j for a <= u < b.

        T is built exactly from f's pieces (an interpolation at degree + 1 nodes is exact
        for a polynomial); pieces wider than 1 are split so a float32 Horner sum in the
        distance to the piece's right end stays accurate (the tail's small values come
        from its high powers)."""
        breaks = sorted(set(self.breaks) | {1.0})
        pieces = []
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            nodes = a + (b - a) * (1 - np.cos(np.pi * (np.arange(self.degree + 1) + 0.5) / (self.degree + 1))) / 2
            f = Polynomial.fit(nodes, self.shape(nodes), self.degree, domain=[a, b], window=[a, b]).convert()
            pieces.append((a, b, (f * Polynomial([0.0, 1.0])).integ()))  # an antiderivative of f q
        # G(u) = int_u^2 f q dq and then T(u) = int_u^2 2 pi C G, piece by piece from q = 2 down.
        tails, g_above, t_above = [], 0.0, 0.0
        for a, b, fq in reversed(pieces):
            g = -(fq - fq(b)) + g_above  # G on [a, b]
            antiderivative = (2.0 * math.pi * self.norm * g).integ()
            t = -(antiderivative - antiderivative(b)) + t_above
            in_distance = t(Polynomial([b, -1.0])).coef  # T(b - s) as a polynomial in s
            tails.append((a, b, np.pad(in_distance, (0, self.degree + 4 - len(in_distance)))))
            g_above, t_above = float(g(a)), float(t(a))
        return tuple(reversed(tails))

    @cached_property
    def axis_variance(self) -> float:
        """The kernel's variance along one axis for h = 1: int x^2 W d^3x = 4 pi / 3 int q^4 C f dq
        (Gauss-Legendre on each piece, exact for q^4 f up to degree 15)."""
        nodes, weights = np.polynomial.legendre.leggauss(8)
        total = 0.0
        for a, b in zip(self.breaks[:-1], self.breaks[1:], strict=True):
            q = a + (b - a) * (nodes + 1) / 2
            total += (b - a) / 2 * float(np.sum(weights * q**4 * self.shape(q)))
        return 4.0 * math.pi / 3.0 * self.norm * total

    def tail(self, u):
        """T(u): the fraction of the kernel's mass beyond u h along one axis (u >= 0), float64."""
        u = np.asarray(u, dtype=np.float64)
        value = np.zeros(u.shape)
        for _, b, coef in reversed(self.tail_pieces):  # the piece with the smallest b > u wins
            s = b - u
            piece = np.full(u.shape, coef[-1])
            for c in coef[-2::-1]:
                piece = piece * s + c
            value = np.where(u < b, piece, value)
        return value

    def cdf(self, u):
        """The fraction of the kernel's mass with x < u h along one axis."""
        u = np.asarray(u, dtype=np.float64)
        t = self.tail(np.minimum(np.abs(u), SUPPORT))
        return np.where(u >= 0, 1.0 - t, t)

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
        Kernel("cubic", 1.0 / math.pi, _cubic, 3.0, (0.0, 1.0, 2.0), 3),
        Kernel("quintic", 1.5**3 / (120.0 * math.pi), _quintic, 3.0, (0.0, 2.0 / 3.0, 4.0 / 3.0, 2.0), 5),
        Kernel("wendland_c2", 21.0 / (16.0 * math.pi), _wendland(4, lambda q: 1.0 + 2.0 * q), 3.0, degree=5),
        Kernel(
            "wendland_c4",
            495.0 / (256.0 * math.pi),
            _wendland(6, lambda q: 1.0 + 3.0 * q + 35.0 / 12.0 * q**2),
            3.0,
            degree=8,
        ),
        Kernel(
            "wendland_c6",
            1365.0 / (512.0 * math.pi),
            _wendland(8, lambda q: 1.0 + 4.0 * q + 6.25 * q**2 + 4.0 * q**3),
            2.5,
            degree=11,
        ),
    )
}
DEFAULT_KERNEL = "cubic"


def kernel(name: str) -> Kernel:
    if name not in KERNELS:
        raise VolVizError(f"unknown kernel {name!r} (known: {', '.join(KERNELS)})", element="kernel")
    return KERNELS[name]
