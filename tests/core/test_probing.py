"""Probes and line profiles against a field trilinear interpolation holds exactly (a
multilinear polynomial in world coordinates, on an axis-aligned and a rotated grid): the
probed values equal the polynomial at the points; outside the box they are NaN."""

import numpy as np
import pytest

from tolerances import PROBE_EXACT
from volviz.core.errors import VolVizError
from volviz.core.probing import line_profile, probe
from volviz.core.volume import Volume


def _multilinear(ijk):
    i, j, k = ijk[..., 0], ijk[..., 1], ijk[..., 2]
    return 0.5 + 0.2 * i - 0.3 * j + 0.1 * k + 0.05 * i * j - 0.02 * j * k + 0.01 * i * j * k


def _grid(affine, shape=(6, 5, 4)):
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    return Volume(_multilinear(ijk).astype(np.float32), affine, "temperature", "K")


def _rotated():
    c, s = np.cos(0.5), np.sin(0.5)
    affine = np.eye(4)
    affine[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.diag([0.1, 0.2, 0.15])
    affine[:3, 3] = (1.0, -2.0, 0.5)
    return affine


@pytest.mark.parametrize("affine", [np.diag([0.1, 0.2, 0.15, 1.0]), _rotated()], ids=["aligned", "rotated"])
def test_probes_equal_the_multilinear_field_at_the_points(affine):
    volume = _grid(affine)
    rng = np.random.default_rng(3)
    ijk = rng.uniform(0, 1, (500, 3)) * (np.array(volume.shape) - 1)
    points = ijk @ affine[:3, :3].T + affine[:3, 3]
    np.testing.assert_allclose(probe(volume, points), _multilinear(ijk), atol=PROBE_EXACT)
    outside = affine[:3, :3] @ np.array([-0.5, 1.0, 1.0]) + affine[:3, 3]
    assert np.isnan(probe(volume, [outside])[0])


def test_a_line_profile_samples_its_ends_and_says_where_it_leaves_the_grid():
    volume = _grid(np.diag([0.1, 0.2, 0.15, 1.0]))
    profile = line_profile(volume, (0.0, 0.0, 0.0), (0.75, 0.0, 0.0), samples=16)  # the grid ends at x = 0.5
    assert profile.distance[0] == 0.0 and profile.distance[-1] == pytest.approx(0.75)
    x = profile.points[:, 0] / 0.1
    expected = np.where(x <= 5 + 1e-9, _multilinear(np.stack([x, 0 * x, 0 * x], axis=-1)), np.nan)
    np.testing.assert_allclose(profile.values, expected, atol=PROBE_EXACT)
    lines = profile.csv().splitlines()
    assert lines[0] == "distance,x,y,z,temperature (K)" and lines[-1].endswith(",") and len(lines) == 17
    with pytest.raises(VolVizError, match="same point"):
        line_profile(volume, (0, 0, 0), (0, 0, 0))
