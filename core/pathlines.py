"""Pathlines: particles carried by a time-varying field (a volume movie's vector steps), the
animated flow of a film. The field between two steps is their linear blend in time (as the
preview blends a slow-motion movie's steps), each trilinear in space; particles move by
classic RK4 in time with ``substeps`` equal steps a frame, from the first frame's time to the
last's. A particle that leaves the box stops where it last was, marked not alive from then on.

For a field linear in time and uniform in space the blend is exact and RK4 integrates the
quadratic path exactly; for a steady field the paths are the streamlines."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import VolVizError
from .streamlines import trilinear_velocity


@dataclass(frozen=True)
class Pathlines:
    """positions (F, N, 3) world, at each frame time; alive (F, N): still inside the box;
    speed (F, N) |v| there and then."""

    times: np.ndarray
    positions: np.ndarray
    alive: np.ndarray
    speed: np.ndarray


def _checked(fields, times):
    times = np.asarray(times, dtype=np.float64)
    if len(fields) < 1 or len(fields) != len(times):
        raise VolVizError(f"{len(fields)} vector steps for {len(times)} times", element="pathlines")
    if len(times) > 1 and not np.all(np.diff(times) > 0):
        raise VolVizError("the steps' times must increase", element="pathlines")
    first = fields[0]
    for field in fields[1:]:
        if field.shape != first.shape or not np.allclose(field.index_to_world, first.index_to_world):
            raise VolVizError("every step's vector grid must lie on the first's grid", element=field.field_name)
    return times


def field_in_time(fields, times):
    """(velocity(points, t), inside(points)): the steps blended linearly in time (held at the
    ends), each trilinear in space."""
    times = _checked(fields, times)
    samplers = [trilinear_velocity(f) for f in fields]
    inside = samplers[0][1]

    def velocity(points, t):
        if len(times) == 1 or t <= times[0]:
            return samplers[0][0](points)
        if t >= times[-1]:
            return samplers[-1][0](points)
        k = int(np.searchsorted(times, t, side="right")) - 1
        w = (t - times[k]) / (times[k + 1] - times[k])
        return (1.0 - w) * samplers[k][0](points) + w * samplers[k + 1][0](points)

    return velocity, inside


def pathline_steps(fields, times, seeds, frame_times, substeps: int = 4):
    """Yields ("pathlines", frames done, frames); returns ``Pathlines`` of ``seeds`` (N, 3)
    at each of ``frame_times`` (increasing; the first is where the seeds start)."""
    if substeps < 1:
        raise VolVizError(f"substeps must be >= 1, got {substeps}", element="pathlines")
    velocity, inside = field_in_time(fields, times)
    frame_times = np.asarray(frame_times, dtype=np.float64)
    if frame_times.ndim != 1 or len(frame_times) < 1 or np.any(np.diff(frame_times) <= 0):
        raise VolVizError("frame times must increase", element="pathlines")
    p = np.atleast_2d(np.asarray(seeds, dtype=np.float64)).copy()
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise VolVizError(f"seeds are (N, 3) finite world points, got shape {p.shape}", element="pathlines")
    alive = inside(p)
    positions = np.empty((len(frame_times), *p.shape))
    alives = np.empty((len(frame_times), len(p)), dtype=bool)
    speeds = np.empty((len(frame_times), len(p)))
    positions[0], alives[0], speeds[0] = p, alive, np.linalg.norm(velocity(p, frame_times[0]), axis=1)
    for f in range(1, len(frame_times)):
        yield "pathlines", f, len(frame_times) - 1
        t0, t1 = frame_times[f - 1], frame_times[f]
        dt = (t1 - t0) / substeps
        for s in range(substeps):
            t = t0 + s * dt
            idx = np.flatnonzero(alive)
            if idx.size == 0:
                break
            q = p[idx]
            k1 = velocity(q, t)
            k2 = velocity(q + 0.5 * dt * k1, t + 0.5 * dt)
            k3 = velocity(q + 0.5 * dt * k2, t + 0.5 * dt)
            k4 = velocity(q + dt * k3, t + dt)
            moved = q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            stays = inside(moved)
            p[idx[stays]] = moved[stays]
            alive[idx[~stays]] = False
        positions[f], alives[f] = p, alive
        speeds[f] = np.linalg.norm(velocity(p, t1), axis=1)
    return Pathlines(frame_times, positions, alives, speeds)
