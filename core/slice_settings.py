"""Slice planes through a volume's box: orthogonal slices and the multi-slice view."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError


@dataclass(frozen=True)
class SliceSettings:
    """planes : ((axis 0|1|2, fraction of the box in [0, 1]), ...)
    opacity : 1 = opaque slices; below 1 they are semi-transparent
    """

    planes: tuple = ()
    opacity: float = 1.0

    def __post_init__(self):
        planes = tuple((int(a), float(f)) for a, f in self.planes)
        if any(a not in (0, 1, 2) or not 0.0 <= f <= 1.0 for a, f in planes):
            raise VolVizError("slice planes need an axis 0, 1 or 2 and a fraction in [0, 1]", element="slices")
        if not 0.0 < self.opacity <= 1.0:
            raise VolVizError("slice opacity must be in (0, 1]", element="slices")
        object.__setattr__(self, "planes", planes)

    @classmethod
    def orthogonal(cls, fractions=(0.5, 0.5, 0.5), opacity: float = 1.0) -> SliceSettings:
        """Three orthogonal slices through the point at these box fractions."""
        return cls(tuple(enumerate(fractions)), opacity)

    @classmethod
    def multi(cls, axis: int, count: int, opacity: float = 0.3) -> SliceSettings:
        """``count`` evenly spaced, semi-transparent slices along one axis (at cell centres)."""
        if count < 1:
            raise VolVizError("a multi-slice view needs at least one slice", element="slices")
        return cls(tuple((axis, (k + 0.5) / count) for k in range(count)), opacity)


def slice_value_image(planes_fraction: float, data: np.ndarray, axis: int) -> np.ndarray:
    """Reference: the trilinear field on an axis-aligned slice at a box fraction, at every
    sample of the other two axes (texel-centre convention, edges clamped)."""
    n = data.shape[axis]
    index = np.clip(planes_fraction * n - 0.5, 0, n - 1)
    lo = int(np.floor(index))
    hi = min(lo + 1, n - 1)
    w = index - lo
    return (1 - w) * np.take(data, lo, axis=axis) + w * np.take(data, hi, axis=axis)
