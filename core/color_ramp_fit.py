"""Fitting a transfer function's colour to the few stops a colour-ramp widget holds.

Blender's ColorRamp holds at most 32 elements, a colour map 256 entries. The stops
are chosen greedily: start from the ends, then add the entry whose colour, as the
ramp would interpolate it (linearly, in scene-linear RGB), is furthest from its own
in display (sRGB) values, until the ramp holds ``max_stops`` or reproduces every
entry within ``tolerance``.
"""

from __future__ import annotations

import numpy as np

from .color_space import linear_to_srgb

MAX_RAMP_STOPS = 32  # Blender's ColorRamp (MAXCOLORBAND)
# Below this, in display units, a stop is not worth its place (a tenth of an 8-bit step).
DEFAULT_TOLERANCE = 0.1 / 255.0


def _interpolated(u, rgb, chosen) -> np.ndarray:
    idx = np.flatnonzero(chosen)
    return np.stack([np.interp(u, u[idx], rgb[idx, c]) for c in range(3)], axis=-1)


def fit_stops(points, max_stops: int = MAX_RAMP_STOPS, tolerance: float = DEFAULT_TOLERANCE):
    """At most ``max_stops`` of the colour points ((u, rgb), ...) reproducing the rest best."""
    points = tuple(points)
    if len(points) <= max_stops:
        return points
    u = np.array([p for p, _ in points])
    rgb = np.array([c for _, c in points], dtype=np.float64)
    target = linear_to_srgb(rgb)
    chosen = np.zeros(len(points), dtype=bool)
    chosen[[0, -1]] = True
    while chosen.sum() < max_stops:
        error = np.abs(linear_to_srgb(_interpolated(u, rgb, chosen)) - target).max(axis=1)
        worst = int(np.argmax(error))
        if error[worst] <= tolerance:
            break
        chosen[worst] = True
    return tuple(points[i] for i in np.flatnonzero(chosen))
