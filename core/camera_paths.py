"""Camera moves over a frame range, as one camera-to-world matrix a frame (4x4, column-vector
convention, Blender's camera axes: looking along -Z, +Y up): a turntable about a point, a
flight along a path of points, and a move between two views.

Each returns ``count`` matrices, frame k of the range the k-th; ``addon.bridge.keyframes`` puts
them on a Blender camera as keyframes.
"""

from __future__ import annotations

import math

import numpy as np

from .camera import look_at
from .errors import VolVizError


def _check_count(count: int) -> None:
    if count < 1:
        raise VolVizError(f"a camera move needs at least one frame, got {count}", element="frames")


def orbit_angles(degrees: float, count: int) -> np.ndarray:
    """(count,) angles in radians of a turntable of ``degrees``: from 0 to ``degrees`` on the
    last frame, except for whole turns (360, 720, ...), whose last frame stops one step short
    so that the film loops without showing a frame twice."""
    _check_count(count)
    if not math.isfinite(degrees):
        raise VolVizError(f"an orbit needs a finite angle, got {degrees}", element="--orbit")
    whole_turns = degrees != 0 and abs(degrees) % 360.0 == 0.0
    steps = count if whole_turns else max(count - 1, 1)
    return np.radians(degrees) * np.arange(count) / steps


def orbit(camera_to_world, centre, degrees: float, count: int, axis=(0.0, 0.0, 1.0)) -> list[np.ndarray]:
    """The camera turned about the line through ``centre`` along ``axis`` (right-handed:
    positive degrees counter-clockwise seen from +axis), keeping its distance and its view of
    the centre: the framing of the first frame on every frame."""
    start = np.asarray(camera_to_world, dtype=np.float64)
    centre = np.asarray(centre, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    if np.linalg.norm(axis) == 0:
        raise VolVizError("an orbit needs an axis of non-zero length", element="--orbit")
    axis = axis / np.linalg.norm(axis)
    frames = []
    for angle in orbit_angles(degrees, count):
        turn = np.eye(4)
        turn[:3, :3] = _rotation(axis, angle)
        turn[:3, 3] = centre - turn[:3, :3] @ centre
        frames.append(turn @ start)
    return frames


def _rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation matrix about the unit ``axis`` by ``angle`` radians."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def along_path(points, count: int, target=None, up=(0.0, 0.0, 1.0)) -> list[np.ndarray]:
    """The camera flown along the polyline through ``points`` ((N, 3), N >= 2) at constant
    speed (equal arc length a frame, first point to last), looking at ``target`` (a point)
    or, with None, ahead along the path."""
    _check_count(count)
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise VolVizError(f"a camera path needs 2 or more finite x, y, z points, got shape {pts.shape}", element="path")
    lengths = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(lengths)])
    if travelled[-1] <= 0:
        raise VolVizError("a camera path needs points that do not all coincide", element="path")
    at = np.linspace(0.0, travelled[-1], count) if count > 1 else np.zeros(1)
    eyes = np.stack([np.interp(at, travelled, pts[:, c]) for c in range(3)], axis=1)
    # Ahead: the path's direction at each eye (the segment it is on), a small step along it.
    segment = np.clip(np.searchsorted(travelled, at, side="right") - 1, 0, len(lengths) - 1)
    while np.any(lengths[segment] == 0):  # repeated points: the next real segment's direction
        segment = np.where(lengths[segment] == 0, np.minimum(segment + 1, len(lengths) - 1), segment)
    ahead = pts[segment + 1] - pts[segment]
    frames = []
    for eye, direction in zip(eyes, ahead, strict=True):
        looked_at = np.asarray(target, dtype=np.float64) if target is not None else eye + direction
        frames.append(look_at(eye, looked_at, _up_for(looked_at - eye, up)))
    return frames


def _up_for(forward: np.ndarray, up) -> np.ndarray:
    """``up``, or where the view runs along it another axis, so that the camera can roll."""
    up = np.asarray(up, dtype=np.float64)
    f = forward / (np.linalg.norm(forward) or 1.0)
    if abs(float(np.dot(f, up / np.linalg.norm(up)))) > 0.999:
        return np.array([0.0, 1.0, 0.0]) if abs(f[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    return up


def between_views(first, last, count: int) -> list[np.ndarray]:
    """The camera moved from the view ``first`` to ``last`` (camera-to-world 4x4 each): its
    position along the straight line, its orientation by spherical interpolation (slerp)."""
    _check_count(count)
    a, b = (np.asarray(m, dtype=np.float64) for m in (first, last))
    qa, qb = _quaternion(a[:3, :3]), _quaternion(b[:3, :3])
    frames = []
    for t in np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1):
        m = np.eye(4)
        m[:3, :3] = _matrix(_slerp(qa, qb, float(t)))
        m[:3, 3] = (1.0 - t) * a[:3, 3] + t * b[:3, 3]
        frames.append(m)
    return frames


def _quaternion(r: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of the rotation matrix ``r`` (Shepperd's method, stable for every angle)."""
    r = _orthonormal(r)
    trace = np.trace(r)
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + r[i, i] - r[j, j] - r[k, k], 1e-300))
        q = [0.0] * 4
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q = np.asarray(q)
    return q / np.linalg.norm(q)


def _orthonormal(r: np.ndarray) -> np.ndarray:
    """The rotation nearest ``r`` (a camera matrix may carry scale)."""
    u, _s, vt = np.linalg.svd(r)
    return u @ vt


def _slerp(qa: np.ndarray, qb: np.ndarray, t: float) -> np.ndarray:
    dot = float(np.dot(qa, qb))
    if dot < 0.0:  # the shorter way round
        qb, dot = -qb, -dot
    if dot > 0.9995:
        q = qa + t * (qb - qa)
        return q / np.linalg.norm(q)
    theta = math.acos(dot)
    return (math.sin((1.0 - t) * theta) * qa + math.sin(t * theta) * qb) / math.sin(theta)


def _matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
