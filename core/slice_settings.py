"""Slice planes through a volume's box: orthogonal slices and the multi-slice view."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError


@dataclass(frozen=True)
class SliceSettings:
    """planes : ((axis 0|1|2, fraction of the box in [0, 1]), ...)
    opacity : 1 = opaque slices; below 1 they are semi-transparent
    oblique : world planes (nx, ny, nz, d), n.p + d = 0, each a slice in any orientation
        (clipped to the volume's box where it is drawn)
    """

    planes: tuple = ()
    opacity: float = 1.0
    oblique: tuple = ()

    def __post_init__(self):
        planes = tuple((int(a), float(f)) for a, f in self.planes)
        if any(a not in (0, 1, 2) or not 0.0 <= f <= 1.0 for a, f in planes):
            raise VolVizError("slice planes need an axis 0, 1 or 2 and a fraction in [0, 1]", element="slices")
        if not 0.0 < self.opacity <= 1.0:
            raise VolVizError("slice opacity must be in (0, 1]", element="slices")
        oblique = tuple(tuple(float(c) for c in plane) for plane in self.oblique)
        if any(len(p) != 4 or not np.all(np.isfinite(p)) or not np.linalg.norm(p[:3]) > 0 for p in oblique):
            raise VolVizError("an oblique slice needs a finite plane (nx, ny, nz, d), normal not 0", element="slices")
        object.__setattr__(self, "planes", planes)
        object.__setattr__(self, "oblique", oblique)

    @property
    def count(self) -> int:
        return len(self.planes) + len(self.oblique)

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


CUBE_EDGES = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]


def _corner(n: int) -> np.ndarray:
    return np.array([(n >> 0) & 1, (n >> 1) & 1, (n >> 2) & 1], dtype=np.float64)


def plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane of ``normal``, (u, v, n) right-handed."""
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    u = np.cross(helper, n)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def box_polygon(plane) -> np.ndarray:
    """The polygon (k, 3), k = 3..6, where the plane (nx, ny, nz, d), in the box's own
    coordinates (n.t + d = 0), cuts the unit box [0, 1]^3, ordered around its centre; (0, 3)
    when it misses the box."""
    plane = np.asarray(plane, dtype=np.float64)
    n, d = plane[:3], plane[3]
    points = []
    for a, b in CUBE_EDGES:
        pa, pb = _corner(a), _corner(b)
        sa, sb = n @ pa + d, n @ pb + d
        points += [p for p, s in ((pa, sa), (pb, sb)) if s == 0.0]
        if sa * sb < 0.0:
            points.append(pa + (pb - pa) * (sa / (sa - sb)))
    if len(points) < 3:
        return np.zeros((0, 3))
    points = np.unique(np.round(np.array(points), 12), axis=0)
    if len(points) < 3:
        return np.zeros((0, 3))
    centre = points.mean(axis=0)
    u, v = plane_basis(n)
    return points[np.argsort(np.arctan2((points - centre) @ v, (points - centre) @ u))]


def texture_plane(world_plane, tex_to_world) -> np.ndarray:
    """A world plane (nx, ny, nz, d) in texture coordinates: the row vector times tex_to_world."""
    return np.asarray(world_plane, dtype=np.float64) @ np.asarray(tex_to_world, dtype=np.float64)


def trilinear_at(data: np.ndarray, tex_points) -> np.ndarray:
    """The field at texture-space points (texel centres at (i + 1/2) / n, edges clamped), as
    the GPU's linear filter samples it."""
    from scipy.ndimage import map_coordinates

    shape = np.asarray(data.shape, dtype=np.float64)
    index = np.clip(np.asarray(tex_points, dtype=np.float64) * shape - 0.5, 0.0, shape - 1.0)
    return map_coordinates(np.asarray(data, dtype=np.float64), index.T, order=1, mode="nearest")


def slice_value_image(planes_fraction: float, data: np.ndarray, axis: int) -> np.ndarray:
    """Reference: the trilinear field on an axis-aligned slice at a box fraction, at every
    sample of the other two axes (texel-centre convention, edges clamped)."""
    n = data.shape[axis]
    index = np.clip(planes_fraction * n - 0.5, 0, n - 1)
    lo = int(np.floor(index))
    hi = min(lo + 1, n - 1)
    w = index - lo
    return (1 - w) * np.take(data, lo, axis=axis) + w * np.take(data, hi, axis=axis)
