"""Analytic test and demo fields, sampled on a grid's vertices."""

from __future__ import annotations

import numpy as np

from .volume import Volume, affine_from_voxel_size


def grid_points(shape, index_to_world) -> np.ndarray:
    """(nx, ny, nz, 3) world positions of every grid vertex."""
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    return ijk @ index_to_world[:3, :3].T + index_to_world[:3, 3]


def gaussian_blobs(shape=(64, 64, 64), size=2.0, blobs=None) -> Volume:
    """A cube of edge ``size`` centred on the origin holding a sum of Gaussians.

    blobs : ((centre (3,), sigma, amplitude), ...); default: three offset blobs.
    """
    if blobs is None:
        blobs = (((-0.3, -0.2, 0.0), 0.28, 1.0), ((0.35, 0.1, 0.15), 0.2, 0.8), ((0.0, 0.3, -0.35), 0.15, 0.6))
    shape = tuple(int(n) for n in shape)
    voxel = size / max(shape)
    origin = -0.5 * voxel * (np.asarray(shape) - 1)
    affine = affine_from_voxel_size(voxel, origin)
    p = grid_points(shape, affine)
    field = np.zeros(shape)
    for centre, width, amplitude in blobs:
        r2 = np.sum((p - np.asarray(centre)) ** 2, axis=-1)
        field += amplitude * np.exp(-0.5 * r2 / width**2)
    return Volume(field.astype(np.float32), affine, field_name="density")


def single_voxel(shape, index, index_to_world, value=1.0) -> Volume:
    """Zero everywhere except ``value`` at one voxel (the registration test)."""
    data = np.zeros(shape, dtype=np.float32)
    data[tuple(index)] = value
    return Volume(data, index_to_world, field_name="density")


def homogeneous_box(shape, index_to_world, value=1.0) -> Volume:
    """The same value at every voxel (analytic slab tests)."""
    return Volume(np.full(shape, value, dtype=np.float32), index_to_world, field_name="density")


def jittered_hex_mesh(n: int, jitter: float = 0.25, seed: int = 0, lo: float = 0.0, hi: float = 1.0):
    """(points (M, 3), hexahedra (n^3, 8) VTK corner order) of an n^3 grid of cells over
    [lo, hi]^3 whose interior nodes are moved by up to ``jitter`` cell sizes (so the cells are
    not parallelepipeds and trilinear maps are really non-linear). Cells in i, j, k order."""
    rng = np.random.default_rng(seed)
    a = np.linspace(lo, hi, n + 1)
    points = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)
    d = (hi - lo) / n
    inner = np.all((points > lo + 1e-9) & (points < hi - 1e-9), axis=1)
    points[inner] += rng.uniform(-jitter * d, jitter * d, (int(inner.sum()), 3))
    i, j, k = (c.ravel() for c in np.meshgrid(*(np.arange(n),) * 3, indexing="ij"))

    def node(di, dj, dk):
        return ((i + di) * (n + 1) + (j + dj)) * (n + 1) + (k + dk)

    corners = ((0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1))
    return points, np.stack([node(*c) for c in corners], axis=1).astype(np.int64)


def gaussian_density(points, centre=(0.5, 0.5, 0.5), sigma: float = 0.1, mass: float = 1.0) -> np.ndarray:
    """The density of a Gaussian cloud of total ``mass``: mass / (2 pi sigma^2)^(3/2) exp(-r^2 / 2 sigma^2)."""
    r2 = np.sum((np.asarray(points, np.float64) - np.asarray(centre)) ** 2, axis=-1)
    return mass * (2.0 * np.pi * sigma**2) ** -1.5 * np.exp(-0.5 * r2 / sigma**2)


def gaussian_lattice_particles(n: int, sigma: float = 0.1, eta: float = 1.2, jitter: float = 0.1, seed: int = 0):
    """(positions (n^3, 3), masses, smoothing lengths) of SPH particles sampling
    ``gaussian_density`` (unit mass, centred in the unit cube): a lattice of spacing
    dx = 1/n jittered by up to ``jitter`` dx, each particle carrying rho(x) dx^3, h = eta dx."""
    rng = np.random.default_rng(seed)
    dx = 1.0 / n
    a = (np.arange(n) + 0.5) * dx
    pos = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)
    pos += rng.uniform(-jitter * dx, jitter * dx, pos.shape)
    masses = gaussian_density(pos, sigma=sigma) * dx**3
    return pos, masses, np.full(len(pos), eta * dx)
