"""Compact volume textures: what each texture format stores, what it costs in memory and
what it adds in error against float32.

``float32`` (R32F) holds the values as they are. The compact formats hold the value
normalised over the data's own range, t = (v - lo) / (hi - lo), and the shader decodes
it by folding (lo, hi) into the TF normalisation and the threshold (no extra work per
sample): ``half`` (R16F: 11 significant bits, finest near lo), ``unorm16`` (R16: 65536
even levels), ``unorm8`` (R8: 256 levels). A log-scale TF needs the values themselves
(float32), as do label maps (IDs).

Quantisation error bound of a value, as a fraction of the data's range (round to nearest):
half 2^-12 (t in [1/2, 1]), unorm16 1/2 / 65535, unorm8 1/2 / 255.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError


@dataclass(frozen=True)
class Precision:
    name: str
    texture_format: str
    bytes_per_voxel: int
    value_error: float  # bound on |decoded - value| / (hi - lo)
    label: str


PRECISIONS = {
    p.name: p
    for p in (
        Precision("float32", "R32F", 4, 0.0, "Float (32-bit)"),
        Precision("half", "R16F", 2, 2.0**-12, "Half Float (16-bit)"),
        Precision("unorm16", "R16", 2, 0.5 / 65535, "Normalised 16-bit"),
        Precision("unorm8", "R8", 1, 0.5 / 255, "Normalised 8-bit"),
    )
}
# What the budget rule uses before it halves the resolution: the 16-bit format with the
# smaller error bound (normalised 16-bit: 7.6e-6 of the range, where half's is 2.4e-4).
COMPACT_BEFORE_HALVING = "unorm16"


def precision(name: str) -> Precision:
    if name not in PRECISIONS:
        raise VolVizError(f"unknown texture precision {name!r} (known: {', '.join(PRECISIONS)})", element="texture")
    return PRECISIONS[name]


@dataclass(frozen=True)
class Encoding:
    """value = lo + span * stored (span 1, lo 0: the values themselves)."""

    lo: float = 0.0
    span: float = 1.0

    def stored(self, values) -> np.ndarray:
        return ((np.asarray(values, dtype=np.float64) - self.lo) / self.span).astype(np.float32)

    def normalisation(self, offset: float, scale: float) -> tuple[float, float]:
        """The TF's (offset, scale), u = (v - offset) scale, for stored values t:
        u = (t - (offset - lo) / span) (scale span)."""
        return (offset - self.lo) / self.span, scale * self.span


def encoding_for(data: np.ndarray, name: str) -> Encoding:
    """How a volume's values are stored in a texture of precision ``name``."""
    if precision(name).name == "float32":
        return Encoding()
    lo, hi = float(np.min(data)), float(np.max(data))
    return Encoding(lo, hi - lo if hi > lo else 1.0)


def check_usable(name: str, log_scale: bool, labels: bool) -> None:
    if name != "float32" and (log_scale or labels):
        what = "a log-scale transfer function" if log_scale else "a label map"
        raise VolVizError(f"{what} needs float32 textures (got {name})", element="texture precision")
