"""Streamlines of a vector field, the CPU reference: classic fourth-order Runge-Kutta with an
adaptive step by step doubling (a step of h against two of h/2; their difference / 15 is the
local error, kept under ``tolerance``; the two half steps are kept), all seeds advanced
together. The field is sampled as the preview samples it (trilinear between grid vertices,
in world coordinates) or given as a function of world points.

A line ends where it leaves the grid's box (its last point inside), where the speed falls
under ``min_speed``, at ``max_length`` (the last step shortened to end on it) or after
``max_steps`` steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError
from .vector_fields import VectorVolume

ORDER = 4  # of the classic Runge-Kutta step
END_REASONS = ("box", "speed", "length", "steps")


@dataclass(frozen=True)
class StreamlineSettings:
    """tolerance : the local error a step may make, in world units of position.
    step : the first step, in world units of length travelled; max_step, min_step bound it.
    fixed : keep ``step`` (no error control): for measuring the scheme's order."""

    tolerance: float = 1e-6
    step: float = 0.01
    max_step: float = 0.1
    min_step: float = 1e-7
    max_length: float = np.inf
    max_steps: int = 10_000
    min_speed: float = 1e-9
    fixed: bool = False

    def __post_init__(self):
        if not (self.tolerance > 0 and self.step > 0 and self.max_step >= self.min_step > 0):
            raise VolVizError("tolerance and steps must be > 0, min_step <= max_step", element="streamlines")
        if not self.max_length > 0 or self.max_steps < 1:
            raise VolVizError("max_length must be > 0 and max_steps >= 1", element="streamlines")


@dataclass(frozen=True)
class Streamline:
    """points (M, 3) world positions from the seed; speed (M,) |v| there; arc (M,) the length
    travelled to each (integrated with the positions, ds/dt = |v|); end: why it ended."""

    points: np.ndarray
    speed: np.ndarray
    arc: np.ndarray
    end: str

    @property
    def length(self) -> float:
        return float(self.arc[-1])


def trilinear_velocity(field: VectorVolume):
    """(velocity, inside): functions of (N, 3) world points, the field trilinearly interpolated
    there and whether each lies in the box of grid vertices."""
    from scipy.ndimage import map_coordinates

    inverse = np.linalg.inv(field.index_to_world)
    upper = np.asarray(field.shape, dtype=np.float64) - 1.0
    data = [field.data[..., c].astype(np.float64) for c in range(3)]

    def index(points):
        return points @ inverse[:3, :3].T + inverse[:3, 3]

    def velocity(points):
        ijk = np.clip(index(points), 0.0, upper).T
        return np.stack([map_coordinates(d, ijk, order=1, mode="nearest") for d in data], axis=1)

    def inside(points):
        ijk = index(points)
        return np.all((ijk >= -1e-9) & (ijk <= upper + 1e-9), axis=1)

    return velocity, inside


def rk4_step(velocity, p, dt):
    """One classic Runge-Kutta step of dp/dt = v(p) (and ds/dt = |v|) of ``dt`` (N,) from
    ``p`` (N, 3): (the new points, the arc length travelled)."""
    k1 = velocity(p)
    k2 = velocity(p + 0.5 * dt[:, None] * k1)
    k3 = velocity(p + 0.5 * dt[:, None] * k2)
    k4 = velocity(p + dt[:, None] * k3)
    speeds = [np.linalg.norm(k, axis=1) for k in (k1, k2, k3, k4)]
    moved = p + dt[:, None] / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return moved, dt / 6.0 * (speeds[0] + 2 * speeds[1] + 2 * speeds[2] + speeds[3])


def trace(field, seeds, settings: StreamlineSettings | None = None, inside=None) -> list[Streamline]:
    """One streamline per seed ((N, 3) world points), downstream. ``field``: a VectorVolume
    (trilinear, ending at its box) or a function of (N, 3) points (with ``inside``, a function
    saying which points are in the domain; everywhere without it)."""
    settings = settings or StreamlineSettings()
    if isinstance(field, VectorVolume):
        velocity, inside = trilinear_velocity(field)
    else:
        velocity = field
        inside = inside or (lambda points: np.ones(len(points), dtype=bool))
    seeds = np.atleast_2d(np.asarray(seeds, dtype=np.float64))
    if seeds.ndim != 2 or seeds.shape[1] != 3 or not np.all(np.isfinite(seeds)):
        raise VolVizError(f"seeds are (N, 3) finite world points, got shape {seeds.shape}", element="streamlines")
    n = len(seeds)
    paths = [[p] for p in seeds]
    speeds = [[s] for s in np.linalg.norm(velocity(seeds), axis=1)]
    arcs = [[0.0] for _ in range(n)]
    ends = ["" for _ in range(n)]
    travelled = np.zeros(n)
    p = seeds.copy()
    step = np.full(n, settings.step)  # length per step
    active = inside(p)
    for k in np.flatnonzero(~active):
        ends[k] = "box"
    steps = 0
    while active.any():
        idx = np.flatnonzero(active)
        v = velocity(p[idx])
        speed = np.linalg.norm(v, axis=1)
        slow = speed < settings.min_speed
        for k in idx[slow]:
            ends[k] = "speed"
        active[idx[slow]] = False
        idx, speed = idx[~slow], speed[~slow]
        if steps >= settings.max_steps:
            for k in idx:
                ends[k] = "steps"
            break
        if idx.size == 0:
            break
        remaining = settings.max_length - travelled[idx]
        length = np.minimum(step[idx], remaining)
        dt = length / speed
        full, _ = rk4_step(velocity, p[idx], dt)
        first, arc_first = rk4_step(velocity, p[idx], dt / 2)
        half, arc_second = rk4_step(velocity, first, dt / 2)
        arc = arc_first + arc_second
        if settings.fixed:
            accept = np.ones(idx.size, dtype=bool)
        else:
            error = np.linalg.norm(half - full, axis=1) / 15.0
            accept = (error <= settings.tolerance) | (step[idx] <= settings.min_step)
            grow = 0.9 * (settings.tolerance / np.maximum(error, 1e-300)) ** (1.0 / (ORDER + 1))
            step[idx] = np.clip(step[idx] * np.clip(grow, 0.2, 5.0), settings.min_step, settings.max_step)
        moved, new, arc = idx[accept], half[accept], arc[accept]
        leaving = ~inside(new)
        for k in moved[leaving]:
            ends[k] = "box"
        active[moved[leaving]] = False
        keep, new, arc = moved[~leaving], new[~leaving], arc[~leaving]
        travelled[keep] += arc
        p[keep] = new
        keep_speed = np.linalg.norm(velocity(new), axis=1) if keep.size else np.zeros(0)
        for k, point, s in zip(keep, new, keep_speed, strict=True):
            paths[k].append(point)
            speeds[k].append(s)
            arcs[k].append(travelled[k])
        done = keep[travelled[keep] >= settings.max_length * (1 - 1e-12)]
        for k in done:
            ends[k] = "length"
        active[done] = False
        steps += 1
    return [Streamline(np.array(paths[k]), np.array(speeds[k]), np.array(arcs[k]), ends[k]) for k in range(n)]
