"""An independent reference for the SPH benchmark's error: the exact cell average of the
SPH density field over a sample of voxels, by brute-force quadrature.

The density field is rho(x) = sum_j m_j W(|x - x_j|, h_j) with the cubic spline (M4,
support 2h, W = 1/(pi h^3) f(q)), written here again from its formula, not taken from
VolViz. A voxel's value is the mean of rho over the voxel (its mass / its volume), what a
grid that conserves mass holds: taken by the midpoint rule on SUB^3 points per voxel over
every particle whose support reaches the voxel (a k-d tree finds them). Nothing of
VolViz's plan, levels, cell-integral factors or GPU pass is used, so VolViz and Sarracen
are measured against the same yardstick. The quadrature's own error is measured by
``--check`` (SUB against 2 SUB on the same voxels) and printed with the table.
"""

from __future__ import annotations

import math

import numpy as np

SUB = 12  # midpoint points per voxel edge


def cubic_w(r: np.ndarray, h: np.ndarray) -> np.ndarray:
    q = r / h
    f = np.where(q < 1.0, 1.0 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2.0, 0.25 * (2.0 - q) ** 3, 0.0))
    return f / (math.pi * h**3)


def sample_voxels(weights: np.ndarray, count: int, seed: int = 7) -> np.ndarray:
    """(count, 3) voxel indices: three quarters drawn in proportion to ``weights`` (where the
    mass is), a quarter uniformly over the grid (the faint outskirts and empty voxels)."""
    rng = np.random.default_rng(seed)
    flat = np.asarray(weights, dtype=np.float64).ravel()
    by_mass = rng.choice(flat.size, size=count - count // 4, replace=False, p=flat / flat.sum())
    uniform = rng.choice(flat.size, size=count // 4, replace=False)
    picked = np.unique(np.concatenate([by_mass, uniform]))
    return np.stack(np.unravel_index(picked, weights.shape), axis=1)


def voxel_means(pos, h, m, origin, spacing, voxels, sub: int = SUB) -> np.ndarray:
    """The mean of the SPH density over each voxel of ``voxels`` ((k, 3) indices; voxel
    (i, j, k) is centred on origin + (i, j, k) spacing)."""
    from scipy.spatial import cKDTree

    pos, h, m = (np.asarray(a, dtype=np.float64) for a in (pos, h, m))
    spacing = np.asarray(spacing, dtype=np.float64)
    tree = cKDTree(pos)
    offsets = (np.arange(sub) + 0.5) / sub - 0.5
    local = np.stack(np.meshgrid(offsets, offsets, offsets, indexing="ij"), axis=-1).reshape(-1, 3) * spacing
    half_diagonal = 0.5 * float(np.linalg.norm(spacing))
    reach = half_diagonal + 2.0 * float(h.max())
    means = np.empty(len(voxels))
    for n, ijk in enumerate(np.asarray(voxels)):
        centre = np.asarray(origin, dtype=np.float64) + ijk * spacing
        near = np.asarray(tree.query_ball_point(centre, reach), dtype=np.int64)
        if near.size:
            near = near[np.linalg.norm(pos[near] - centre, axis=1) < half_diagonal + 2.0 * h[near]]
        if near.size == 0:
            means[n] = 0.0
            continue
        total = 0.0
        for chunk in np.array_split(near, max(1, near.size // 2048 + 1)):
            r = np.linalg.norm((centre + local)[:, None, :] - pos[chunk][None, :, :], axis=2)
            total += float((cubic_w(r, h[chunk][None, :]) * m[chunk][None, :]).sum())
        means[n] = total / len(local)
    return means


def sampled_l1(values: np.ndarray, voxels: np.ndarray, exact: np.ndarray) -> float:
    """sum |value - exact| / sum exact over the sampled voxels."""
    got = np.asarray(values, dtype=np.float64)[tuple(np.asarray(voxels).T)]
    return float(np.abs(got - exact).sum() / exact.sum())
