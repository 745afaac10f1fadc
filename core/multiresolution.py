"""Coarser copies of a volume for GPUs whose texture limits or memory it exceeds."""

from __future__ import annotations

import numpy as np

from .volume import Volume


def downsample(volume: Volume) -> Volume:
    """Half the resolution: each new voxel averages a 2x2x2 block (edges padded).

    New sample i' sits at old index 2 i' + 1/2, so the affine gains a factor
    2 and a half-voxel shift: the volume keeps its place in the world.
    """
    data = volume.data
    pad = [(0, n % 2) for n in data.shape]
    padded = np.pad(data, pad, mode="edge") if any(p for _, p in pad) else data
    nx, ny, nz = (n // 2 for n in padded.shape)
    coarse = padded.reshape(nx, 2, ny, 2, nz, 2).mean(axis=(1, 3, 5), dtype=np.float64)
    scale = np.diag([2.0, 2.0, 2.0, 1.0])
    scale[:3, 3] = 0.5
    return Volume(coarse.astype(np.float32), volume.index_to_world @ scale, volume.field_name, volume.units)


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
        if max(volume.shape) <= max_texture_size:
            if volume.data.size * 4 <= budget_bytes:
                return volume, level, "float32"
            compact_bytes = PRECISIONS[COMPACT_BEFORE_HALVING].bytes_per_voxel
            if compact and volume.data.size * compact_bytes <= budget_bytes:
                return volume, level, COMPACT_BEFORE_HALVING
        if max(volume.shape) == 1:
            return volume, level, "float32"
        volume = downsample(volume)
        level += 1
