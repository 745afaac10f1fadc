"""Streamlines against closed forms and an independent integrator: a solid-body rotation's
are circles (their radius kept after turns), a uniform field's straight lines of the asked
length, an ABC flow on the same trilinear field as SciPy's ``solve_ivp`` (DOP853, rtol 1e-10)
traces it, and the classic RK4 step's order measured by halving a fixed step."""

import numpy as np
import pytest

from tolerances import STREAMLINE_ABC, STREAMLINE_CIRCLE_RADIUS
from volviz.core.streamlines import ORDER, StreamlineSettings, trace, trilinear_velocity
from volviz.core.vector_fields import VectorVolume


def _grid_points(shape, affine):
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    return ijk @ affine[:3, :3].T + affine[:3, 3]


def _field(function, n=33, extent=1.0):
    voxel = 2 * extent / (n - 1)
    affine = np.diag([voxel, voxel, voxel, 1.0])
    affine[:3, 3] = -extent
    return VectorVolume(function(_grid_points((n, n, n), affine)).astype(np.float32), affine)


def _rotation(p):
    return np.stack([-p[..., 1], p[..., 0], np.zeros(p.shape[:-1])], axis=-1)  # omega = z


def test_a_rotations_streamlines_are_circles_that_keep_their_radius():
    field = _field(_rotation)  # linear: the trilinear field is the rotation itself
    seeds = np.array([[0.3, 0.0, 0.1], [0.0, -0.6, -0.2], [0.5, 0.5, 0.0]])
    radii = np.linalg.norm(seeds[:, :2], axis=1)
    turns = 3
    settings = StreamlineSettings(tolerance=1e-9, step=0.01, max_length=float(turns * 2 * np.pi * radii.min()))
    for line, r, z in zip(trace(field, seeds, settings), radii, seeds[:, 2], strict=True):
        assert line.end == "length"
        drift = np.abs(np.linalg.norm(line.points[:, :2], axis=1) - r).max()
        assert drift < STREAMLINE_CIRCLE_RADIUS * r, drift
        np.testing.assert_allclose(line.points[:, 2], z, atol=1e-6)
        np.testing.assert_allclose(line.speed, r, rtol=1e-5)


def test_a_uniform_fields_streamlines_are_straight_lines_of_the_asked_length():
    direction = np.array([1.0, 0.5, -0.25])
    field = _field(lambda p: np.broadcast_to(direction, p.shape))
    seeds = np.array([[-0.5, -0.5, 0.5], [-0.9, 0.0, 0.0]])
    lines = trace(field, seeds, StreamlineSettings(max_length=0.8, step=0.05))
    for line, seed in zip(lines, seeds, strict=True):
        assert line.end == "length" and line.length == pytest.approx(0.8, rel=1e-9)
        offsets = line.points - seed
        unit = direction / np.linalg.norm(direction)
        np.testing.assert_allclose(offsets - np.outer(offsets @ unit, unit), 0.0, atol=1e-9)  # on the line
    short = trace(field, [[0.9, 0.9, 0.0]], StreamlineSettings(max_length=5.0, step=0.05))[0]
    assert short.end == "box" and np.all(np.abs(short.points) <= 1.0 + 1e-9)


def _abc(p, a=1.0, b=0.7, c=0.43):
    x, y, z = (np.pi * p[..., k] for k in range(3))
    return np.stack([a * np.sin(z) + c * np.cos(y), b * np.sin(x) + a * np.cos(z), c * np.sin(y) + b * np.cos(x)], -1)


def test_an_abc_flow_traces_as_solve_ivp_traces_the_same_trilinear_field():
    from scipy.integrate import solve_ivp

    field = _field(_abc, n=41)
    velocity, _inside = trilinear_velocity(field)
    seeds = np.array([[0.1, -0.2, 0.05], [-0.3, 0.25, -0.1]])
    length = 0.5
    settings = StreamlineSettings(tolerance=1e-10, step=0.005, max_step=0.02, max_length=length)
    for line, seed in zip(trace(field, seeds, settings), seeds, strict=True):
        assert line.end == "length"

        def rhs(_t, y):
            v = velocity(y[:3][None])[0]
            return np.concatenate([v, [np.linalg.norm(v)]])  # the arc length as a fourth state

        def arc(_t, y, length=line.length):
            return y[3] - length

        arc.terminal = True
        reference = solve_ivp(rhs, (0, 100), [*seed, 0.0], method="DOP853", rtol=1e-10, atol=1e-12, events=arc)
        end = reference.y_events[0][0][:3]
        assert np.linalg.norm(line.points[-1] - end) < STREAMLINE_ABC, np.linalg.norm(line.points[-1] - end)


def test_the_rk4_step_converges_at_its_order():
    """A smooth field given as a function (no trilinear kinks): fixed steps h, h/2, h/4 to the
    same arc length, the end point's error against solve_ivp falls by 2^4 a halving."""
    from scipy.integrate import solve_ivp

    seed = np.array([0.1, -0.2, 0.05])
    errors = []
    for step in (0.08, 0.04, 0.02):
        line = trace(_abc, [seed], StreamlineSettings(step=step, max_step=step, fixed=True, max_length=0.96))[0]

        def rhs(_t, y):
            v = _abc(y[:3][None])[0]
            return np.concatenate([v, [np.linalg.norm(v)]])

        def arc(_t, y, length=line.length):
            return y[3] - length

        arc.terminal = True
        reference = solve_ivp(rhs, (0, 100), [*seed, 0.0], method="DOP853", rtol=1e-12, atol=1e-13, events=arc)
        errors.append(np.linalg.norm(line.points[-1] - reference.y_events[0][0][:3]))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > ORDER - 0.3), (errors, orders)
