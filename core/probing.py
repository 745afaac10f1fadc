"""Values of a volume at points: a probe at one point, a profile along a line (ParaView's
Probe and Plot Over Line), sampled as the preview samples the field (trilinear between grid
vertices, the vertex values at the vertices), in world coordinates. Points outside the grid's
box are NaN in the result and said so, never extrapolated."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError
from .volume import Volume


def index_points(volume: Volume, points) -> np.ndarray:
    """(N, 3) fractional grid indices of (N, 3) world points."""
    points = np.atleast_2d(np.asarray(points, dtype=np.float64))
    if points.ndim != 2 or points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise VolVizError(f"points are (N, 3) finite world positions, got shape {points.shape}", element="probe")
    inverse = np.linalg.inv(volume.index_to_world)
    return points @ inverse[:3, :3].T + inverse[:3, 3]


def probe(volume: Volume, points) -> np.ndarray:
    """(N,) float64: the field trilinearly interpolated at world ``points`` (N, 3); NaN where a
    point lies outside the box of grid vertices (no extrapolation)."""
    from scipy.ndimage import map_coordinates

    ijk = index_points(volume, points)
    upper = np.asarray(volume.shape, dtype=np.float64) - 1.0
    eps = 1e-9 * np.maximum(upper, 1.0)
    inside = np.all((ijk >= -eps) & (ijk <= upper + eps), axis=1)
    values = np.full(len(ijk), np.nan)
    if inside.any():
        clamped = np.clip(ijk[inside], 0.0, upper)
        data = volume.data.astype(np.float64)
        values[inside] = map_coordinates(data, clamped.T, order=1, mode="nearest")
    return values


@dataclass(frozen=True)
class Profile:
    """A field along the segment from ``start`` to ``end``: ``distance`` (world units from the
    start) and ``values`` (NaN outside the grid) at ``points``."""

    start: tuple
    end: tuple
    points: np.ndarray
    distance: np.ndarray
    values: np.ndarray
    field_name: str
    units: str

    def csv(self) -> str:
        """distance, x, y, z, value: one row a sample, a header naming the field and its unit."""
        unit = f" ({self.units})" if self.units else ""
        rows = [f"distance,x,y,z,{self.field_name}{unit}"]
        for d, p, v in zip(self.distance, self.points, self.values, strict=True):
            rows.append(f"{d:.9g},{p[0]:.9g},{p[1]:.9g},{p[2]:.9g},{'' if np.isnan(v) else f'{v:.9g}'}")
        return "\n".join(rows) + "\n"


def line_profile(volume: Volume, start, end, samples: int = 200) -> Profile:
    """``samples`` (>= 2) equally spaced probes from ``start`` to ``end`` (world points, both
    ends included)."""
    start, end = (np.asarray(p, dtype=np.float64).reshape(3) for p in (start, end))
    if samples < 2:
        raise VolVizError(f"a line needs at least 2 samples, got {samples}", element="--samples")
    if np.allclose(start, end):
        raise VolVizError("a line's two ends are the same point", element="--line")
    t = np.linspace(0.0, 1.0, int(samples))
    points = start + t[:, None] * (end - start)
    return Profile(
        tuple(start),
        tuple(end),
        points,
        t * float(np.linalg.norm(end - start)),
        probe(volume, points),
        volume.field_name,
        volume.units,
    )
