"""Empty-space skipping: which bricks of a volume a transfer function leaves transparent.

The volume is cut into bricks of BRICK^3 voxels. A brick's value range is
taken over it and a one-voxel apron (a trilinear sample inside a brick reads
voxels up to one beyond it), so no sample it holds can fall outside it. A brick is
empty when the TF's extinction is exactly 0 over its whole value range, as
the LUT interpolates it: the ray-marcher then jumps over it and the image is
bit-identical, since every skipped sample would have added exactly nothing.

What the ray-marcher reads per brick is its skip distance (``skip_distances``):
0 for a brick that may be visible, else the Chebyshev distance (in bricks) to
the nearest one that may be: every brick nearer than that is empty too, so a
ray in empty space leaves the whole cube of empty bricks around it in one
jump instead of crossing them one at a time.
"""

from __future__ import annotations

import numpy as np

from .transfer_function import LUT_SIZE, TransferFunction

BRICK = 8


def _reduce_bricks(values: np.ndarray, brick: int, axis: int, op) -> np.ndarray:
    """op over each run of ``brick`` entries along ``axis`` and the one entry either side of
    it (the apron; none beyond the ends, as clamped sampling reads the edge itself)."""
    n = values.shape[axis]
    along = np.moveaxis(values, axis, 0)  # a view
    full = n - n % brick
    parts = [op.reduce(along[:full].reshape(full // brick, brick, *along.shape[1:]), axis=1)] if full else []
    if full < n:
        parts.append(op.reduce(along[full:], axis=0, keepdims=True))
    inner = np.concatenate(parts) if len(parts) > 1 else parts[0]
    starts = np.arange(0, n, brick)
    op(inner[:-1], along[starts[1:]], out=inner[:-1])  # the next brick's first entry
    op(inner[1:], along[starts[1:] - 1], out=inner[1:])  # the previous brick's last entry
    return np.moveaxis(inner, 0, axis)


def brick_value_ranges(data: np.ndarray, brick: int = BRICK) -> tuple[np.ndarray, np.ndarray]:
    """(mins, maxs), each (bx, by, bz) float32: value range each brick's samples can read.

    A trilinear sample inside brick b reads voxels up to one beyond it, so a brick's
    range is taken over its voxels and a one-voxel apron. A box reduction is separable:
    one axis at a time, the first pass over the whole volume by reshaping (no copy),
    the others over arrays a brick's length smaller, where a 3x3x3 neighbourhood filter
    would compute a range at every voxel of the volume (the first frame of every new
    volume waits on this; the timings: docs/benchmarks.md, "Volume movies: playback rate").
    """
    values = np.asarray(data, dtype=np.float32)
    ranges = []
    for op in (np.minimum, np.maximum):
        reduced = values
        for axis in range(values.ndim):
            reduced = _reduce_bricks(reduced, brick, axis, op)
        ranges.append(reduced)
    return ranges[0], ranges[1]


def occupancy(mins: np.ndarray, maxs: np.ndarray, tf: TransferFunction, lut_size: int = LUT_SIZE) -> np.ndarray:
    """(bx, by, bz) float32: 1 where the brick may be visible, 0 where it is surely transparent."""
    sigma = tf.lut(lut_size)[:, 3]
    positive = np.concatenate([[0], np.cumsum(sigma > 0)])  # positive[k] = count of sigma > 0 below entry k
    # The LUT is sampled with linear filtering: u in [0, 1] reads entries floor and ceil of u (N - 1).
    lo = np.floor(tf.normalise(mins) * (lut_size - 1)).astype(np.int64)
    hi = np.ceil(tf.normalise(maxs) * (lut_size - 1)).astype(np.int64)
    visible = positive[hi + 1] - positive[lo] > 0
    return visible.astype(np.float32)


def skip_distances(visible: np.ndarray) -> np.ndarray:
    """(bx, by, bz) float32 of a brick mask (non-zero: may be visible): 0 on visible bricks,
    elsewhere the Chebyshev distance to the nearest visible brick (>= 1), so the bricks within
    distance d - 1 of an empty brick are all empty. Without any visible brick, every brick
    gets the grid's largest side (the cube around any brick then covers the grid)."""
    from scipy import ndimage

    empty = np.asarray(visible) == 0
    if empty.all():
        return np.full(empty.shape, float(max(empty.shape)), dtype=np.float32)
    return ndimage.distance_transform_cdt(empty, metric="chessboard").astype(np.float32)
