"""Robust value statistics of a Volume: range, percentiles and a histogram,
for transfer-function defaults and the panel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .sparse_volume import SparseVolume
from .volume import Volume

# Percentiles that bound the default TF range: outliers (a hot pixel, a
# padding value) do not squash the colour map.
ROBUST_PERCENTILES = (0.5, 99.5)
HISTOGRAM_BINS = 48
# The fine histogram kept with a volume, rebinned over the transfer function's range for the
# panel (``histogram_line``).
FINE_BINS = 512
SPARK = " ▁▂▃▄▅▆▇█"
# Largest sample the percentiles are estimated from (a strided subset beyond).
MAX_SAMPLES = 1 << 22


@dataclass(frozen=True)
class ValueStatistics:
    minimum: float
    maximum: float
    robust_low: float
    robust_high: float
    histogram: tuple[int, ...]
    bin_edges: tuple[float, ...]
    dtype: str
    masked_voxels: int
    fine_counts: tuple[int, ...] = ()
    fine_range: tuple[float, float] = (0.0, 1.0)

    def sparkline(self) -> str:
        """The histogram as one line of block characters (log counts)."""
        counts = np.log1p(np.asarray(self.histogram, dtype=np.float64))
        top = counts.max() or 1.0
        return "".join(SPARK[int(round(c / top * (len(SPARK) - 1)))] for c in counts)

    def robust_range(self) -> tuple[float, float]:
        """(low, high) percentiles, widened to the full range when they coincide."""
        if self.robust_high > self.robust_low:
            return self.robust_low, self.robust_high
        if self.maximum > self.minimum:
            return self.minimum, self.maximum
        return self.maximum - max(1.0, abs(self.maximum)), self.maximum


def value_statistics(volume: Volume | SparseVolume) -> ValueStatistics:
    """Statistics over the valid (unmasked) voxels; of a sparse volume, over its stored bricks."""
    if isinstance(volume, SparseVolume):
        flat, dtype, masked = volume.values(), "float32", 0
    else:
        values = volume.data if volume.active is None else volume.data[volume.active]
        flat, dtype, masked = values.ravel(), volume.source_dtype, volume.masked_voxels
    if flat.size == 0:
        flat = np.zeros(1, np.float32)
    stride = max(1, flat.size // MAX_SAMPLES)
    sample = flat[::stride]
    low, high = np.percentile(sample, ROBUST_PERCENTILES)
    lo, hi = float(flat.min()), float(flat.max())
    # A field constant to float32's rounding (a rotation's vorticity: 3 +- 2e-7) has no span
    # NumPy can cut into bins: a unit one instead, as for an exactly constant field.
    resolvable = hi - lo > 64 * float(np.finfo(np.float32).eps) * max(abs(lo), abs(hi))
    top = hi if resolvable else lo + 1.0
    counts, edges = np.histogram(flat, bins=HISTOGRAM_BINS, range=(lo, top))
    fine, _ = np.histogram(flat, bins=FINE_BINS, range=(lo, top))
    return ValueStatistics(
        lo,
        hi,
        float(low),
        float(high),
        tuple(int(c) for c in counts),
        tuple(float(e) for e in edges),
        dtype,
        masked,
        tuple(int(c) for c in fine),
        (lo, top),
    )


def histogram_line(fine_counts, fine_range, tf, width: int = HISTOGRAM_BINS, log_counts: bool = True) -> str:
    """The data's histogram over the transfer function's range (Min to Max, linear or log10 as
    the TF normalises), as ``width`` block characters of linear or log counts: what the
    colour ramp below it spans. Values outside the range are left out."""
    counts = np.asarray(fine_counts, dtype=np.float64)
    if counts.size == 0:
        return ""
    lo, hi = fine_range
    centres = lo + (np.arange(counts.size) + 0.5) * (hi - lo) / counts.size
    if tf.log_scale:
        with np.errstate(divide="ignore", invalid="ignore"):
            centres = np.where(centres > 0, np.log10(np.maximum(centres, 1e-300)), -np.inf)
    offset, scale = tf.normalisation
    u = (centres - offset) * scale
    inside = (u >= 0.0) & (u <= 1.0)
    line = np.zeros(width)
    np.add.at(line, np.minimum((u[inside] * width).astype(int), width - 1), counts[inside])
    heights = np.log1p(line) if log_counts else line
    top = heights.max() or 1.0
    return "".join(SPARK[int(round(h / top * (len(SPARK) - 1)))] for h in heights)


def percentile_range(volume: Volume, low: float, high: float) -> tuple[float, float]:
    """The ``low`` and ``high`` percentiles (0..100) of the valid voxels, widened to the data's
    range (or a unit range) where they coincide, so a TF can span them."""
    values = volume.data if volume.active is None else volume.data[volume.active]
    flat = values.ravel()
    if flat.size == 0:
        return 0.0, 1.0
    sample = flat[:: max(1, flat.size // MAX_SAMPLES)]
    lo, hi = (float(v) for v in np.percentile(sample, (min(low, high), max(low, high))))
    if hi > lo:
        return lo, hi
    lo, hi = float(flat.min()), float(flat.max())
    return (lo, hi) if hi > lo else (hi - max(1.0, abs(hi)), hi)
