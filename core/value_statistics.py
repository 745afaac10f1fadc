"""Robust value statistics of a Volume: range, percentiles and a histogram,
for transfer-function defaults and the panel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .volume import Volume

# Percentiles that bound the default TF range: outliers (a hot pixel, a
# padding value) do not squash the colour map.
ROBUST_PERCENTILES = (0.5, 99.5)
HISTOGRAM_BINS = 48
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


def value_statistics(volume: Volume) -> ValueStatistics:
    """Statistics over the valid (unmasked) voxels."""
    values = volume.data if volume.active is None else volume.data[volume.active]
    flat = values.ravel()
    if flat.size == 0:
        flat = np.zeros(1, np.float32)
    stride = max(1, flat.size // MAX_SAMPLES)
    sample = flat[::stride]
    low, high = np.percentile(sample, ROBUST_PERCENTILES)
    lo, hi = float(flat.min()), float(flat.max())
    counts, edges = np.histogram(flat, bins=HISTOGRAM_BINS, range=(lo, hi if hi > lo else lo + 1.0))
    return ValueStatistics(
        lo,
        hi,
        float(low),
        float(high),
        tuple(int(c) for c in counts),
        tuple(float(e) for e in edges),
        volume.source_dtype,
        volume.masked_voxels,
    )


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
