"""Vector fields' derived scalars against closed forms: the curl of a solid-body rotation is
twice its angular velocity and its divergence 0, the divergence of a uniform source is three
times its strength (both exact: the fields are linear), on axis-aligned and rotated grids;
a nonlinear field's derivatives converge at the stated order when the voxel is halved."""

import numpy as np
import pytest

from tolerances import VECTOR_LINEAR_EXACT
from volviz.core.errors import VolVizError
from volviz.core.vector_fields import DERIVATIVE_ORDER, VectorVolume


def _rotation_affine(voxel: float, angle: float = 0.4) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(0.3), -np.sin(0.3)], [0.0, np.sin(0.3), np.cos(0.3)]]
    )
    affine = np.eye(4)
    affine[:3, :3] = rot * voxel
    affine[:3, 3] = (-0.3, 0.2, -0.1)
    return affine


def _world_points(shape, affine) -> np.ndarray:
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    return ijk @ affine[:3, :3].T + affine[:3, 3]


AFFINES = {"aligned": np.diag([0.05, 0.08, 0.1, 1.0]), "rotated": _rotation_affine(0.06)}


@pytest.mark.parametrize("affine", AFFINES.values(), ids=AFFINES.keys())
def test_the_curl_of_a_rotation_is_twice_its_angular_velocity(affine):
    omega = np.array([0.3, -0.5, 1.2])
    points = _world_points((9, 8, 7), affine)
    field = VectorVolume(np.cross(omega, points), affine)
    curl = field.curl()
    np.testing.assert_allclose(curl.data, np.broadcast_to(2 * omega, curl.data.shape), atol=VECTOR_LINEAR_EXACT)
    np.testing.assert_allclose(field.divergence().data, 0.0, atol=VECTOR_LINEAR_EXACT)
    expected = np.linalg.norm(np.cross(omega, points), axis=-1)
    np.testing.assert_allclose(field.magnitude().data, expected, rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize(
    "affine", [np.diag([0.05, 0.08, 0.1, 1.0]), _rotation_affine(0.06)], ids=["aligned", "rotated"]
)
def test_the_divergence_of_a_source_is_three_times_its_strength(affine):
    strength = 0.7
    points = _world_points((6, 7, 8), affine)
    field = VectorVolume(strength * (points - (0.1, 0.0, -0.2)), affine)
    np.testing.assert_allclose(field.divergence().data, 3 * strength, atol=VECTOR_LINEAR_EXACT)
    np.testing.assert_allclose(field.curl().data, 0.0, atol=VECTOR_LINEAR_EXACT)


def test_a_nonlinear_fields_derivatives_converge_at_the_stated_order():
    """v = (sin y, sin z, sin x): curl = (-cos z, -cos x, -cos y), div = 0 (ABC-like). The
    largest error over the grid, faces included, falls by 2^order when the voxel halves."""
    errors = []
    for n in (17, 33, 65):
        voxel = 1.0 / (n - 1)
        affine = np.diag([voxel, voxel, voxel, 1.0])
        p = _world_points((n, n, n), affine)
        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        field = VectorVolume(np.stack([np.sin(y), np.sin(z), np.sin(x)], axis=-1), affine)
        exact = np.stack([-np.cos(z), -np.cos(x), -np.cos(y)], axis=-1)
        errors.append(float(np.abs(field.curl().data - exact).max()))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > DERIVATIVE_ORDER - 0.2), (errors, orders)


def test_bad_vector_fields_are_refused_naming_the_voxel():
    data = np.zeros((4, 4, 4, 3), np.float32)
    data[1, 2, 3, 1] = np.nan
    with pytest.raises(VolVizError, match=r"voxel \(1, 2, 3\) component 1"):
        VectorVolume(data, np.eye(4))
    with pytest.raises(VolVizError, match=r"\(nx, ny, nz, 3\)"):
        VectorVolume(np.zeros((4, 4, 4)), np.eye(4))
    with pytest.raises(VolVizError, match="3 voxels along every axis"):
        VectorVolume(np.zeros((2, 4, 4, 3)), np.eye(4)).divergence()
