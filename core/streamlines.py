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
from .progress import run_steps
from .vector_fields import VectorVolume

ORDER = 4  # of the classic Runge-Kutta step
PROGRESS_EVERY = 16  # steps of all lines between two progress reports
END_REASONS = ("box", "speed", "length", "steps")


@dataclass(frozen=True)
class StreamlineSettings:
    """tolerance : the local error a step may make, in world units of position.
    step : the first step, in world units of length travelled; max_step, min_step bound it.
    fixed : one RK4 step of ``step`` at a time, no error control (VTK's fixed step; for
        measuring the scheme's order)."""

    tolerance: float = 1e-6
    step: float = 0.01
    max_step: float = 0.1
    min_step: float = 1e-7
    max_length: float = np.inf
    max_steps: int = 10_000
    min_speed: float = 1e-9
    fixed: bool = False

    @classmethod
    def on_grid(cls, field, *, tolerance, step=None, max_length=None, max_steps=10_000, fixed=False):
        """The settings the operator, ``volviz streamlines`` and the library use on ``field``'s
        grid: the first step ``step`` (default a voxel), steps up to 8 voxels (``fixed``: all
        of ``step``), no length limit where ``max_length`` is None or 0."""
        voxel = min(field.voxel_size)
        step = step or voxel
        return cls(
            tolerance=tolerance,
            step=step,
            max_step=step if fixed else max(8 * voxel, step),
            max_length=max_length or np.inf,
            max_steps=max_steps,
            fixed=fixed,
        )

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
    there (float64, from the float32 grid; clamped to the box) and whether each lies in the
    box of grid vertices. One gather of the three components per cell corner."""
    inverse = np.linalg.inv(field.index_to_world)
    linear, offset = inverse[:3, :3].T.copy(), inverse[:3, 3].copy()
    shape = np.asarray(field.shape)
    upper = shape.astype(np.float64) - 1.0
    flat = field.data.reshape(-1, 3)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    # The corners' offsets in the flat array; an axis of one vertex has no second corner.
    step = np.where(shape > 1, strides, 0)
    corners = [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)]
    corner_offsets = [a * step[0] + b * step[1] + c * step[2] for a, b, c in corners]

    def index(points):
        return points @ linear + offset

    def velocity(points):
        ijk = np.clip(index(points), 0.0, upper)
        low = np.minimum(ijk.astype(np.int64), np.maximum(shape - 2, 0))
        frac = ijk - low
        base = low[:, 0] * strides[0] + low[:, 1] * strides[1] + low[:, 2]
        weights = (1.0 - frac, frac)
        out = np.zeros((len(points), 3))
        for (a, b, c), corner in zip(corners, corner_offsets, strict=True):
            w = weights[a][:, 0] * weights[b][:, 1]
            w *= weights[c][:, 2]
            out += w[:, None] * np.take(flat, base + corner, axis=0)  # take: 4x fancy indexing's speed
        return out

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
    return run_steps(trace_steps(field, seeds, settings, inside))


def trace_steps(field, seeds, settings: StreamlineSettings | None = None, inside=None):
    """``trace`` as a step generator: yields ("trace", steps done, max_steps) every
    PROGRESS_EVERY steps (a point to show progress and to cancel at); returns the lines."""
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
    # Every line's points in one block, filled as they are accepted (count[k] so far); it grows
    # by doubling, so a line of many steps costs no Python list per point.
    capacity = min(settings.max_steps + 1, 64)
    points = np.empty((capacity, n, 3))
    speeds = np.empty((capacity, n))
    arcs = np.empty((capacity, n))
    points[0], speeds[0], arcs[0] = seeds, np.linalg.norm(velocity(seeds), axis=1), 0.0
    count = np.ones(n, dtype=np.int64)
    end = np.full(n, -1, dtype=np.int8)  # index in END_REASONS, -1 while running
    travelled = np.zeros(n)
    p = seeds.copy()
    step = np.full(n, settings.step)  # length per step
    active = inside(p)
    end[~active] = END_REASONS.index("box")
    steps = 0
    while active.any():
        if steps % PROGRESS_EVERY == 0:
            yield "trace", steps, settings.max_steps
        idx = np.flatnonzero(active)
        v = velocity(p[idx])
        speed = np.linalg.norm(v, axis=1)
        slow = speed < settings.min_speed
        end[idx[slow]] = END_REASONS.index("speed")
        active[idx[slow]] = False
        idx, speed = idx[~slow], speed[~slow]
        if steps >= settings.max_steps:
            end[idx] = END_REASONS.index("steps")
            break
        if idx.size == 0:
            break
        remaining = settings.max_length - travelled[idx]
        length = np.minimum(step[idx], remaining)
        dt = length / speed
        if settings.fixed:  # one step of the given length: the scheme alone, as VTK's fixed step
            half, arc = rk4_step(velocity, p[idx], dt)
            accept = np.ones(idx.size, dtype=bool)
        else:
            full, _ = rk4_step(velocity, p[idx], dt)
            first, arc_first = rk4_step(velocity, p[idx], dt / 2)
            half, arc_second = rk4_step(velocity, first, dt / 2)
            arc = arc_first + arc_second
            error = np.linalg.norm(half - full, axis=1) / 15.0
            accept = (error <= settings.tolerance) | (step[idx] <= settings.min_step)
            grow = 0.9 * (settings.tolerance / np.maximum(error, 1e-300)) ** (1.0 / (ORDER + 1))
            step[idx] = np.clip(step[idx] * np.clip(grow, 0.2, 5.0), settings.min_step, settings.max_step)
        moved, new, arc = idx[accept], half[accept], arc[accept]
        leaving = ~inside(new)
        end[moved[leaving]] = END_REASONS.index("box")
        active[moved[leaving]] = False
        keep, new, arc = moved[~leaving], new[~leaving], arc[~leaving]
        travelled[keep] += arc
        p[keep] = new
        if keep.size:
            if count[keep].max() >= len(points):
                points, speeds, arcs = (_grown(a) for a in (points, speeds, arcs))
            at = count[keep]
            points[at, keep] = new
            speeds[at, keep] = np.linalg.norm(velocity(new), axis=1)
            arcs[at, keep] = travelled[keep]
            count[keep] += 1
        done = keep[travelled[keep] >= settings.max_length * (1 - 1e-12)]
        end[done] = END_REASONS.index("length")
        active[done] = False
        steps += 1
    return [
        Streamline(
            points[: count[k], k].copy(), speeds[: count[k], k].copy(), arcs[: count[k], k].copy(), END_REASONS[end[k]]
        )  # fmt: skip
        for k in range(n)
    ]


def _grown(block: np.ndarray) -> np.ndarray:
    grown = np.empty((2 * len(block), *block.shape[1:]), dtype=block.dtype)
    grown[: len(block)] = block
    return grown


def reversed_field(field):
    """-v: its streamlines are the upstream halves."""
    return VectorVolume(-field.data, field.index_to_world, field.field_name, field.units)


def joined_both_ways(ahead, behind) -> list:
    """Each downstream line with its upstream half before it (reversed), the arc from the
    upstream end; it ends as the downstream half ends."""
    joined = []
    for down, up in zip(ahead, behind, strict=True):
        points = np.concatenate([up.points[::-1], down.points[1:]])
        speed = np.concatenate([up.speed[::-1], down.speed[1:]])
        arc = np.concatenate([up.length - up.arc[::-1], up.length + down.arc[1:]])
        joined.append(type(down)(points, speed, arc, down.end))
    return joined
