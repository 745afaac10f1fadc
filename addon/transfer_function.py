"""The transfer function (TF): the single source of truth for colour and extinction.

A TF maps a field value to an RGB colour and an extinction coefficient
sigma (1/metre). Values are first normalised to ``u = (v - vmin) / (vmax - vmin)``
and clamped to [0, 1]; colour and extinction are piecewise linear in u
between control points. The preview's LUT texture, the Cycles material and
the Mitsuba medium are all derived from one TransferFunction.

What the colour means depends on the render style: in emission-absorption
(the preview's composite mode) it is the emitted colour per unit extinction,
so a homogeneous slab of length L shows ``c * (1 - exp(-sigma L))``; in a
scattering render it is the single-scattering albedo.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError

LUT_SIZE = 256


@dataclass(frozen=True)
class TransferFunction:
    """value_range : (vmin, vmax) of the field, vmax > vmin
    color_points : ((u, (r, g, b)), ...) with u ascending in [0, 1], colours in [0, 1]
    extinction_points : ((u, sigma), ...) with u ascending in [0, 1], sigma >= 0 in 1/m
    """

    value_range: tuple[float, float]
    color_points: tuple[tuple[float, tuple[float, float, float]], ...]
    extinction_points: tuple[tuple[float, float], ...]

    def __post_init__(self):
        vmin, vmax = (float(v) for v in self.value_range)
        if not (np.isfinite(vmin) and np.isfinite(vmax)) or vmax <= vmin:
            raise VolVizError(
                f"value range must be finite with max > min, got {self.value_range}", element="transfer function"
            )
        object.__setattr__(self, "value_range", (vmin, vmax))
        for label, points in (("colour", self.color_points), ("extinction", self.extinction_points)):
            us = [float(u) for u, _ in points]
            if not us or any(b < a for a, b in zip(us, us[1:], strict=False)) or us[0] < 0 or us[-1] > 1:
                raise VolVizError(
                    f"{label} points need ascending positions in [0, 1], got {us}", element="transfer function"
                )
        for u, sigma in self.extinction_points:
            if not np.isfinite(sigma) or sigma < 0:
                raise VolVizError(
                    f"extinction at u={u} must be finite and >= 0, got {sigma}", element="transfer function"
                )
        for u, rgb in self.color_points:
            if len(rgb) != 3 or not all(np.isfinite(c) and c >= 0 for c in rgb):
                raise VolVizError(
                    f"colour at u={u} must be 3 finite values >= 0, got {rgb}", element="transfer function"
                )

    def normalise(self, values) -> np.ndarray:
        """u in [0, 1] for field values (clamped)."""
        vmin, vmax = self.value_range
        return np.clip((np.asarray(values, dtype=np.float64) - vmin) / (vmax - vmin), 0.0, 1.0)

    def color_at(self, u) -> np.ndarray:
        """(..., 3) colour at normalised positions u."""
        us = np.array([p for p, _ in self.color_points])
        rgb = np.array([c for _, c in self.color_points], dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        return np.stack([np.interp(u, us, rgb[:, c]) for c in range(3)], axis=-1)

    def extinction_at(self, u) -> np.ndarray:
        """sigma (1/m) at normalised positions u."""
        us = np.array([p for p, _ in self.extinction_points])
        sig = np.array([s for _, s in self.extinction_points], dtype=np.float64)
        return np.interp(np.asarray(u, dtype=np.float64), us, sig)

    def classify(self, values) -> tuple[np.ndarray, np.ndarray]:
        """(colour (..., 3), sigma (...)) for field values."""
        u = self.normalise(values)
        return self.color_at(u), self.extinction_at(u)

    @property
    def max_extinction(self) -> float:
        return max(s for _, s in self.extinction_points)

    def lut(self, size: int = LUT_SIZE) -> np.ndarray:
        """(size, 4) float32 table: RGB colour and sigma at u = i / (size - 1).

        Sampled with linear filtering at texel centres, ``(u (size-1) + 1/2) / size``,
        the table reproduces the piecewise-linear TF exactly at its samples.
        """
        u = np.linspace(0.0, 1.0, size)
        table = np.empty((size, 4), dtype=np.float32)
        table[:, :3] = self.color_at(u)
        table[:, 3] = self.extinction_at(u)
        return table


def ramp(value_range, sigma_max: float, color=(1.0, 1.0, 1.0)) -> TransferFunction:
    """Constant colour, extinction rising linearly from 0 at vmin to sigma_max at vmax."""
    return TransferFunction(
        tuple(value_range), ((0.0, tuple(color)), (1.0, tuple(color))), ((0.0, 0.0), (1.0, float(sigma_max)))
    )


def constant(value_range, sigma: float, color=(1.0, 1.0, 1.0)) -> TransferFunction:
    """Same colour and extinction for every value (homogeneous media, analytic tests)."""
    return TransferFunction(
        tuple(value_range), ((0.0, tuple(color)), (1.0, tuple(color))), ((0.0, float(sigma)), (1.0, float(sigma)))
    )


# Moreland's "cool to warm" diverging map, 5 control points.
COOL_TO_WARM = (
    (0.0, (0.230, 0.299, 0.754)),
    (0.25, (0.552, 0.690, 0.996)),
    (0.5, (0.865, 0.865, 0.865)),
    (0.75, (0.958, 0.604, 0.482)),
    (1.0, (0.706, 0.016, 0.150)),
)


def cool_to_warm(value_range, sigma_max: float) -> TransferFunction:
    """CFD-style colour map with a linear extinction ramp."""
    return TransferFunction(tuple(value_range), COOL_TO_WARM, ((0.0, 0.0), (1.0, float(sigma_max))))


PRESETS = {"grey_ramp": ramp, "cool_to_warm": cool_to_warm}


def default_for(values, sigma_max: float, preset: str = "grey_ramp") -> TransferFunction:
    """A TF spanning the data's range; constant data maps to the top (fully visible)."""
    values = np.asarray(values)
    vmin, vmax = float(values.min()), float(values.max())
    if vmax <= vmin:
        vmin = vmax - max(1.0, abs(vmax))
    return PRESETS[preset]((vmin, vmax), sigma_max)


# Default optical depth across the volume's largest world extent at the top of
# the value range: dense enough to show structure, thin enough to see inside.
DEFAULT_OPTICAL_DEPTH = 8.0


def default_extinction(world_extent: float) -> float:
    """sigma_max (1/m) giving DEFAULT_OPTICAL_DEPTH across ``world_extent`` metres."""
    return DEFAULT_OPTICAL_DEPTH / world_extent
