"""Pathlines against closed forms: a uniform field linear in time (the quadratic path RK4
holds exactly), a steady rotation (circles at the angle w t); particles leaving the box stop."""

import numpy as np
import pytest

from tolerances import PATHLINE_QUADRATIC, PATHLINE_ROTATION_REL
from volviz.core.errors import VolVizError
from volviz.core.pathlines import pathline_steps
from volviz.core.progress import run_steps
from volviz.core.vector_fields import VectorVolume

AFFINE = np.diag([0.25, 0.25, 0.25, 1.0])  # a 9^3 grid over [0, 2]^3


def _uniform(v):
    return VectorVolume(np.broadcast_to(np.asarray(v, np.float32), (9, 9, 9, 3)).copy(), AFFINE)


def test_a_uniform_field_linear_in_time_gives_the_quadratic_path():
    a, b = np.array([0.1, 0.05, 0.0]), np.array([0.2, -0.1, 0.05])
    times = [0.0, 1.0, 2.0, 3.0]
    fields = [_uniform(a + b * t) for t in times]
    seeds = np.array([[0.2, 1.0, 1.0], [0.5, 1.5, 0.3]])
    frames = np.linspace(0.0, 2.5, 11)
    paths = run_steps(pathline_steps(fields, times, seeds, frames, substeps=2))
    exact = seeds[None] + a * frames[:, None, None] + b * (frames**2 / 2)[:, None, None]
    assert paths.alive.all()
    np.testing.assert_allclose(paths.positions, exact, atol=PATHLINE_QUADRATIC)


def test_a_steady_rotation_moves_particles_round_their_circles():
    axis = np.arange(9) * 0.25 - 1.0
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    spin = VectorVolume(np.stack([-y, x, np.zeros_like(z)], axis=-1).astype(np.float32), AFFINE)
    seeds = np.array([[1.5, 1.0, 1.0], [1.0, 1.7, 0.5]])
    frames = np.arange(41) * 0.05
    paths = run_steps(pathline_steps([spin, spin], [0.0, 10.0], seeds, frames))
    r = seeds - [1.0, 1.0, 0.0]
    angle = frames[:, None]
    exact = np.stack([np.cos(angle) * r[:, 0] - np.sin(angle) * r[:, 1],
                      np.sin(angle) * r[:, 0] + np.cos(angle) * r[:, 1]], axis=-1) + 1.0  # fmt: skip
    error = np.linalg.norm(paths.positions[..., :2] - exact, axis=-1) / np.linalg.norm(r[:, :2], axis=1)
    assert error.max() < PATHLINE_ROTATION_REL
    np.testing.assert_array_equal(paths.positions[..., 2], np.broadcast_to(seeds[:, 2], (41, 2)))


def test_a_particle_leaving_the_box_stops_there_and_steps_must_agree():
    fields = [_uniform([1.0, 0.0, 0.0])] * 2
    paths = run_steps(pathline_steps(fields, [0.0, 1.0], [[1.5, 1.0, 1.0]], np.linspace(0, 1, 5)))
    assert paths.alive[:, 0].tolist() == [True, True, True, False, False]
    assert paths.positions[-1, 0, 0] <= 2.0
    with pytest.raises(VolVizError, match="times must increase"):
        run_steps(pathline_steps(fields, [1.0, 0.0], [[1, 1, 1]], [0, 1]))
    other = VectorVolume(np.zeros((5, 5, 5, 3), np.float32), AFFINE)
    with pytest.raises(VolVizError, match="on the first's grid"):
        run_steps(pathline_steps([fields[0], other], [0.0, 1.0], [[1, 1, 1]], [0, 1]))
