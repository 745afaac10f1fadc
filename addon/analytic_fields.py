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
