"""Empty-space skipping: which bricks of a volume a transfer function leaves transparent.

The volume is cut into bricks of BRICK^3 voxels. A brick's value range is
taken over it and a one-voxel apron (a trilinear sample inside a brick reads
voxels up to one beyond it), so no sample it holds can fall outside it. A brick is
empty when the TF's extinction is exactly 0 over its whole value range, as
the LUT interpolates it: the ray-marcher then jumps over it and the image is
bit-identical, since every skipped sample would have added exactly nothing.
"""

from __future__ import annotations

import numpy as np

from .transfer_function import LUT_SIZE, TransferFunction

BRICK = 8


def _neighbourhood(data: np.ndarray, op) -> np.ndarray:
    """op (np.minimum / np.maximum) over each voxel's 3x3x3 neighbourhood, clamped at the
    edges: three separable passes of in-place slice operations (5x faster than
    scipy.ndimage's filters on 256^3 here, which made every new volume's first frame slow)."""
    out = np.array(data, dtype=np.float32, copy=True)
    for axis in range(out.ndim):
        src = out.copy()
        lead = [slice(None)] * out.ndim
        lag = [slice(None)] * out.ndim
        lead[axis], lag[axis] = slice(1, None), slice(None, -1)
        op(out[tuple(lead)], src[tuple(lag)], out=out[tuple(lead)])
        op(out[tuple(lag)], src[tuple(lead)], out=out[tuple(lag)])
    return out


def brick_value_ranges(data: np.ndarray, brick: int = BRICK) -> tuple[np.ndarray, np.ndarray]:
    """(mins, maxs), each (bx, by, bz) float32: value range each brick's samples can read.

    A trilinear sample inside brick b reads voxels up to one beyond it, so each
    voxel first takes the range of its 3x3x3 neighbourhood; bricks then reduce that.
    """
    shape = np.asarray(data.shape)
    bricks = -(-shape // brick)
    pad = [(0, int(b * brick - n)) for b, n in zip(bricks, shape, strict=True)]
    lo = np.pad(_neighbourhood(data, np.minimum), pad, mode="edge")
    hi = np.pad(_neighbourhood(data, np.maximum), pad, mode="edge")
    split = (bricks[0], brick, bricks[1], brick, bricks[2], brick)
    return (
        lo.reshape(split).min(axis=(1, 3, 5)).astype(np.float32),
        hi.reshape(split).max(axis=(1, 3, 5)).astype(np.float32),
    )


def occupancy(mins: np.ndarray, maxs: np.ndarray, tf: TransferFunction, lut_size: int = LUT_SIZE) -> np.ndarray:
    """(bx, by, bz) float32: 1 where the brick may be visible, 0 where it is surely transparent."""
    sigma = tf.lut(lut_size)[:, 3]
    positive = np.concatenate([[0], np.cumsum(sigma > 0)])  # positive[k] = count of sigma > 0 below entry k
    # The LUT is sampled with linear filtering: u in [0, 1] reads entries floor and ceil of u (N - 1).
    lo = np.floor(tf.normalise(mins) * (lut_size - 1)).astype(np.int64)
    hi = np.ceil(tf.normalise(maxs) * (lut_size - 1)).astype(np.int64)
    visible = positive[hi + 1] - positive[lo] > 0
    return visible.astype(np.float32)
