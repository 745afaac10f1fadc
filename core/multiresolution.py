"""Coarser copies of a volume for GPUs whose texture limits or memory it exceeds."""

from __future__ import annotations

import numpy as np

from .volume import Volume

# Output planes (along x) averaged at once: bounds the float64 temporaries to a slab.
SLAB_PLANES = 16
# A field with holes is drawn with its inside mask, a half-float texture beside the field's.
HOLES_MASK_BYTES = 2


def downsample(volume: Volume) -> Volume:
    """Half the resolution: each new voxel averages a 2x2x2 block (edges padded), summed in
    float64 and stored as float32.

    New sample i' sits at old index 2 i' + 1/2, so the affine gains a factor
    2 and a half-voxel shift: the volume keeps its place in the world.

    A field with holes (``Volume.has_holes``) stays one: a new voxel is inside where at least
    half its block is, and holds the mean of the block's inside voxels (the 0s outside left
    out, so the coarse level has no ramp towards the holes either).

    The pairs are added one axis at a time on strided views, a slab of SLAB_PLANES output
    planes at a time: bit for bit numpy's mean over the three pair axes of a 6D reshape, but
    without its strided walk over those axes (the first frame of a volume past the GPU budget
    waits on this; the timings: docs/benchmarks.md, "How cost grows"), its temporaries a
    slab's, not the volume's.
    """
    scale = np.diag([2.0, 2.0, 2.0, 1.0])
    scale[:3, 3] = 0.5
    affine = volume.index_to_world @ scale
    coarse = block_means(volume.data)
    if not volume.has_holes:
        return Volume(coarse, affine, volume.field_name, volume.units)
    coverage = block_means(volume.active.astype(np.float32))  # the block's inside fraction
    inside = coverage >= 0.5
    # The data hold 0 outside: the block's mean over its inside voxels is its mean / coverage.
    values = np.divide(coarse, coverage, out=np.zeros_like(coarse), where=inside)
    return Volume(values, affine, volume.field_name, volume.units, active=inside, zeros_inside=True)


def block_means(data: np.ndarray) -> np.ndarray:
    """The float32 means of the 2x2x2 blocks of ``data`` (edges padded), summed in float64."""
    pad = [(0, n % 2) for n in data.shape]
    padded = np.pad(data, pad, mode="edge") if any(p for _, p in pad) else data
    nx, ny, nz = (n // 2 for n in padded.shape)
    coarse = np.empty((nx, ny, nz), dtype=np.float32)
    for start in range(0, nx, SLAB_PLANES):
        stop = min(nx, start + SLAB_PLANES)
        block = padded[2 * start : 2 * stop]
        pairs = block[0::2].astype(np.float64)
        pairs += block[1::2]
        pairs = pairs[:, 0::2] + pairs[:, 1::2]
        pairs = pairs[:, :, 0::2] + pairs[:, :, 1::2]
        coarse[start:stop] = pairs * 0.125
    return coarse


def fit(volume: Volume, max_texture_size: int, budget_bytes: int) -> tuple[Volume, int]:
    """The finest level (0 = full) whose every axis fits the texture limit and
    whose float32 texture fits the memory budget."""
    volume, level, _precision = fit_compact(volume, max_texture_size, budget_bytes, compact=False)
    return volume, level


def fit_compact(volume: Volume, max_texture_size: int, budget_bytes: int, compact: bool = True):
    """(volume, level, precision name): the finest level whose every axis fits the texture
    limit and whose texture fits the budget, at float32 or, when ``compact``, at 16 bits a
    voxel before the resolution is halved (``texture_precision.COMPACT_BEFORE_HALVING``)."""
    from .texture_precision import COMPACT_BEFORE_HALVING, PRECISIONS

    level = 0
    while True:
        mask = HOLES_MASK_BYTES if volume.has_holes else 0  # its inside mask's texture beside it
        if max(volume.shape) <= max_texture_size:
            if volume.data.size * (4 + mask) <= budget_bytes:
                return volume, level, "float32"
            compact_bytes = PRECISIONS[COMPACT_BEFORE_HALVING].bytes_per_voxel + mask
            if compact and volume.data.size * compact_bytes <= budget_bytes:
                return volume, level, COMPACT_BEFORE_HALVING
        if max(volume.shape) == 1:
            return volume, level, "float32"
        volume = downsample(volume)
        level += 1
