"""The TF panel's histogram picture: the data's histogram (every voxel's, ``value_statistics``'
fine counts) over the transfer function's value range, one column a bin, its height the count
(on a log scale by default), coloured by the TF's colour there, with the TF's relative
extinction drawn over it as a white line: where the opacity falls on the data."""

from __future__ import annotations

import numpy as np

BACKGROUND = (0.08, 0.08, 0.08, 1.0)
LINE = (1.0, 1.0, 1.0, 1.0)


def column_counts(fine_counts, fine_range, value_range, columns: int) -> np.ndarray:
    """(columns,) the fine bins whose centres fall in each of ``columns`` equal bins over
    ``value_range`` (a bin of the data's histogram belongs to one column)."""
    counts = np.asarray(fine_counts, dtype=np.float64)
    lo, hi = fine_range
    centres = lo + (np.arange(len(counts)) + 0.5) * (hi - lo) / len(counts)
    vmin, vmax = value_range
    column = np.floor((centres - vmin) / (vmax - vmin) * columns).astype(np.int64)
    keep = (column >= 0) & (column < columns)
    return np.bincount(column[keep], weights=counts[keep], minlength=columns)


def bar_heights(counts: np.ndarray, height: int, log_counts: bool = True) -> np.ndarray:
    """(columns,) bar heights in pixels: count / largest, or log(1 + count) / log(1 + largest)."""
    top = float(counts.max()) if counts.size else 0.0
    if top <= 0:
        return np.zeros(len(counts), dtype=np.int64)
    scaled = np.log1p(counts) / np.log1p(top) if log_counts else counts / top
    return np.rint(scaled * height).astype(np.int64)


def histogram_image(fine_counts, fine_range, tf, width: int = 256, height: int = 80, log_counts: bool = True):
    """(height, width, 4) float32 RGBA, row 0 at the bottom (Blender's image order)."""
    counts = column_counts(fine_counts, fine_range, tf.value_range, width)
    heights = bar_heights(counts, height, log_counts)
    u = (np.arange(width) + 0.5) / width
    colours = tf.color_at(u)
    image = np.empty((height, width, 4), np.float32)
    image[:] = BACKGROUND
    rows = np.arange(height)[:, None]
    bars = rows < heights[None, :]
    image[bars, :3] = np.broadcast_to(colours[None], (height, width, 3))[bars]
    extinction = tf.extinction_at(u)
    top = float(extinction.max()) or 1.0
    line = np.clip(np.rint(extinction / top * (height - 1)).astype(np.int64), 0, height - 1)
    image[line, np.arange(width)] = LINE
    return image
