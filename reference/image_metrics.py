"""Image comparison metrics on linear float images (height, width, channels)."""

from __future__ import annotations

import numpy as np


def rmse(a, b) -> float:
    """Root-mean-square difference over all pixels and channels."""
    d = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    return float(np.sqrt(np.mean(d * d)))


def max_abs(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64))))


def relative_mean_difference(a, b) -> float:
    """(mean(a) - mean(b)) / mean(b): a bias in overall brightness."""
    mb = float(np.mean(b))
    return (float(np.mean(a)) - mb) / mb if mb != 0 else float("inf")


def weighted_centroid(weights) -> tuple[float, float]:
    """(x, y) pixel-coordinate centroid of a (height, width) weight image.

    Pixel (c, r) contributes at its centre (c + 1/2, r + 1/2); x right, y down.
    """
    w = np.clip(np.asarray(weights, dtype=np.float64), 0.0, None)
    total = w.sum()
    if total <= 0:
        raise ValueError("weight image is empty")
    rows, cols = np.mgrid[0 : w.shape[0], 0 : w.shape[1]] + 0.5
    return float((w * cols).sum() / total), float((w * rows).sum() / total)


def compare(a, b) -> dict:
    """The metrics a report shows for two renders of the same view."""
    return {
        "rmse": rmse(a, b),
        "max_abs": max_abs(a, b),
        "mean_a": float(np.mean(a)),
        "mean_b": float(np.mean(b)),
        "relative_mean_difference": relative_mean_difference(a, b),
    }
