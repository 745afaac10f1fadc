"""What lies under the mouse in a volume: along a view ray, the point where the transfer
function's emission-absorption composite is half opaque (its transmittance falls to 1/2: the
depth a viewer sees the volume at), sampled as the preview samples (trilinear, the ray
clipped to the box, a step of half a voxel); where the ray never gets that opaque, the point
of the largest value along it (what MIP shows). The value there, and the vector where the
volume carries one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .probing import probe
from .streamlines import trilinear_velocity
from .vector_fields import carried_vector
from .volume import Volume

HALF_OPAQUE = 0.5  # the transmittance that says where a viewer sees the volume


@dataclass(frozen=True)
class RayProbe:
    """point (3,) world; value there; vector (3,) or None; how: "half opaque" or "largest"."""

    point: np.ndarray
    value: float
    vector: np.ndarray | None
    how: str

    def text(self, field: str, units: str = "") -> str:
        """The status bar's line."""
        where = ", ".join(f"{c:.4g}" for c in self.point)
        unit = f" {units}" if units else ""
        vector = ""
        if self.vector is not None:
            vector = f"  v ({', '.join(f'{c:.4g}' for c in self.vector)}) |v| {np.linalg.norm(self.vector):.4g}"
        return f"{field} {self.value:.6g}{unit} at ({where}) [{self.how}]{vector}"


def box_span(volume: Volume, origin, direction) -> tuple[float, float] | None:
    """(t_in, t_out) of the ray origin + t direction through the box of grid vertices, None if it misses."""
    inverse = np.linalg.inv(volume.index_to_world)
    o = inverse[:3, :3] @ np.asarray(origin, float) + inverse[:3, 3]
    d = inverse[:3, :3] @ np.asarray(direction, float)
    upper = np.asarray(volume.shape, float) - 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = (0.0 - o) / d, (upper - o) / d
    near, far = np.where(d != 0, np.minimum(t0, t1), -np.inf), np.where(d != 0, np.maximum(t0, t1), np.inf)
    outside = (d == 0) & ((o < 0) | (o > upper))
    t_in, t_out = max(float(near.max()), 0.0), float(far.min())
    if outside.any() or t_out <= t_in:
        return None
    return t_in, t_out


def probe_ray(volume: Volume, tf, origin, direction) -> RayProbe | None:
    """The probe of a ray (world origin and direction) through ``volume`` with transfer
    function ``tf``; None where it misses the box."""
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    span = box_span(volume, origin, direction)
    if span is None:
        return None
    step = 0.5 * min(volume.voxel_size)
    t = np.arange(span[0], span[1] + 1e-12, step)
    points = np.asarray(origin, float) + t[:, None] * direction
    values = np.nan_to_num(probe(volume, points), nan=0.0)
    sigma = tf.extinction_at(tf.normalise(values))
    transmittance = np.exp(-np.cumsum(sigma * step))
    opaque = np.flatnonzero(transmittance <= HALF_OPAQUE)
    k, how = (int(opaque[0]), "half opaque") if opaque.size else (int(np.argmax(values)), "largest")
    vector = None
    if volume.vector is not None:
        velocity, _inside = trilinear_velocity(carried_vector(volume))
        vector = velocity(points[k][None])[0]
    return RayProbe(points[k], float(values[k]), vector, how)
