"""Smoothing lengths and densities for snapshots that do not store them.

* ``knn_smoothing_lengths``: h_i = r_k(i) / 2, half the distance to the k-th
  nearest other particle, so the kernel support 2h just reaches k
  neighbours (the choice VolViz uses by default; deterministic and one tree
  query).
* ``eta_smoothing_lengths``: h = eta (m / rho)^(1/3) (Price 2012, eta = 1.2
  for the cubic spline), iterated with rho from the SPH sum, starting from
  the k-NN value; a fixed number of iterations, stopping early when the
  largest relative change is below ``tol``.
* ``sph_densities``: rho_i = sum_j m_j W(|x_i - x_j|, h_i) over the
  neighbours within 2 h_i, self included (the gather form).

All use scipy's cKDTree with every core.
"""

from __future__ import annotations

import numpy as np

from .errors import VolVizError
from .particles import Particles
from .sph_kernels import SUPPORT, kernel

DEFAULT_NEIGHBOURS = 32
SMOOTHING_METHODS = ("knn", "eta")


def knn_smoothing_lengths(positions: np.ndarray, neighbours: int = DEFAULT_NEIGHBOURS) -> np.ndarray:
    """(N,) h = half the distance to the k-th nearest other particle (k clipped to N - 1).

    Duplicate positions give h = 0 only when more than k particles coincide;
    a single particle gets h = 0 (deposited as a point mass).
    """
    from scipy.spatial import cKDTree  # imported where used: the command line's help stays quick

    n = len(positions)
    k = min(int(neighbours), n - 1)
    if k < 1:
        return np.zeros(n)
    distances, _ = cKDTree(positions).query(positions, k=k + 1, workers=-1)
    return 0.5 * distances[:, -1]


def _neighbour_pairs(tree, points: np.ndarray, radii, chunk: int):
    """Per chunk of ``points``: (start, stop, owner, other) with ``owner`` the chunk-local index
    of a point and ``other`` the tree index of each neighbour within its radius (a scalar or
    one per point)."""
    radii = np.broadcast_to(np.asarray(radii, dtype=np.float64), (len(points),))
    for start in range(0, len(points), chunk):
        stop = min(start + chunk, len(points))
        lists = tree.query_ball_point(points[start:stop], radii[start:stop], workers=-1)
        lengths = np.fromiter((len(x) for x in lists), dtype=np.int64, count=stop - start)
        owner = np.repeat(np.arange(stop - start), lengths)
        other = np.concatenate(lists).astype(np.int64) if lengths.sum() else np.zeros(0, np.int64)
        yield start, stop, owner, other


def _kernel_sum(w, masses, r, h, owner, count) -> np.ndarray:
    """sum over pairs of m W(r, h) per owner; pairs with h = 0 contribute nothing."""
    contrib = np.where(h > 0, masses * w(r, np.where(h > 0, h, 1.0)), 0.0)
    return np.bincount(owner, contrib, minlength=count)


def sph_densities(positions, masses, smoothing_lengths, kernel_name: str = "cubic", chunk: int = 200_000) -> np.ndarray:
    """(N,) rho_i = sum_j m_j W(r_ij, h_i), in mass per world unit cubed."""
    from scipy.spatial import cKDTree  # imported where used: the command line's help stays quick

    w = kernel(kernel_name)
    h = np.asarray(smoothing_lengths, dtype=np.float64)
    rho = np.empty(len(positions))
    for start, stop, owner, other in _neighbour_pairs(cKDTree(positions), positions, SUPPORT * h, chunk):
        r = np.linalg.norm(positions[start + owner] - positions[other], axis=1)
        rho[start:stop] = _kernel_sum(w, masses[other], r, h[start + owner], owner, stop - start)
    return rho


def scatter_sum_at(points, positions, masses, smoothing_lengths, kernel_name: str = "cubic", chunk: int = 50_000):
    """(M,) sum_j m_j W(|x - x_j|, h_j) at world points x: the SPH density field itself
    (each particle with its own h), which a resampled grid converges to."""
    from scipy.spatial import cKDTree  # imported where used: the command line's help stays quick

    w = kernel(kernel_name)
    points = np.asarray(points, dtype=np.float64)
    h = np.asarray(smoothing_lengths, dtype=np.float64)
    reach = SUPPORT * float(h.max(initial=0.0))
    out = np.zeros(len(points))
    for start, stop, owner, other in _neighbour_pairs(cKDTree(positions), points, reach, chunk):
        r = np.linalg.norm(points[start + owner] - positions[other], axis=1)
        out[start:stop] = _kernel_sum(w, masses[other], r, h[other], owner, stop - start)
    return out


def eta_smoothing_lengths(
    positions, masses, eta: float = 1.2, neighbours: int = DEFAULT_NEIGHBOURS, iterations: int = 5, tol: float = 1e-3
) -> np.ndarray:
    """(N,) h = eta (m / rho)^(1/3), rho by the SPH sum with that h, iterated."""
    h = knn_smoothing_lengths(positions, neighbours)
    for _ in range(iterations):
        rho = sph_densities(positions, masses, h)
        positive = (rho > 0) & (masses > 0)
        new = np.where(positive, eta * np.cbrt(np.where(positive, masses / np.where(rho > 0, rho, 1.0), 0.0)), h)
        change = np.max(np.abs(new - h) / np.maximum(h, 1e-300)) if len(h) else 0.0
        h = new
        if change < tol:
            break
    return h


def complete(
    particles: Particles, *, method: str = "knn", neighbours: int = DEFAULT_NEIGHBOURS, kernel_name: str = "cubic"
) -> tuple[Particles, list[str]]:
    """Particles with smoothing lengths and densities filled in where missing,
    and the notes saying what was estimated and how."""
    if method not in SMOOTHING_METHODS:
        raise VolVizError(f"smoothing method must be one of {SMOOTHING_METHODS}", element="smoothing")
    notes = []
    h = particles.smoothing_lengths
    if h is None:
        if method == "knn":
            h = knn_smoothing_lengths(particles.positions, neighbours)
            notes.append(f"smoothing lengths: half the distance to neighbour number {neighbours}")
        else:
            h = eta_smoothing_lengths(particles.positions, particles.masses, neighbours=neighbours)
            notes.append("smoothing lengths: h = 1.2 (m/rho)^(1/3), iterated with the SPH density")
    rho = particles.densities
    if rho is None:
        rho = sph_densities(particles.positions, particles.masses, h, kernel_name)
        notes.append(f"densities: SPH sum with the {kernel_name} kernel")
    return particles.with_estimates(h, rho), notes
