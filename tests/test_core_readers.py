"""Reading .npy grids: placement, dtypes, and clear errors for bad files."""

import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.readers import read_grid


def test_array_axes_voxel_size_and_origin(tmp_path):
    data = np.arange(24, dtype=np.uint16).reshape(2, 3, 4)
    np.save(tmp_path / "g.npy", data)
    (volume,) = read_grid(tmp_path / "g.npy", voxel_size=(0.5, 0.25, 2.0), origin=(1.0, -1.0, 3.0))
    assert volume.shape == (2, 3, 4)
    assert volume.data.dtype == np.float32
    assert volume.data[1, 2, 3] == 23.0
    np.testing.assert_allclose(volume.index_to_world_points([(1, 2, 3)]), [[1.5, -0.5, 9.0]])
    assert volume.voxel_size == (0.5, 0.25, 2.0)
    assert volume.field_name == "g"


def test_box_covers_half_a_voxel_beyond_the_outer_samples(tmp_path):
    np.save(tmp_path / "g.npy", np.zeros((4, 2, 1), np.float32))
    (volume,) = read_grid(tmp_path / "g.npy", voxel_size=1.0)
    corners = volume.world_corners()
    np.testing.assert_allclose(corners.min(axis=0), [-0.5, -0.5, -0.5])
    np.testing.assert_allclose(corners.max(axis=0), [3.5, 1.5, 0.5])


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: np.save(p, np.zeros((4, 4))), "expected a 3D array"),
        (lambda p: np.save(p, np.array([[[1.0, np.nan]]])), r"voxel \(0, 0, 1\) is not finite"),
        (lambda p: np.save(p, np.full((1, 1, 2), 1e300)), "exceeds float32 range"),
        (lambda p: np.save(p, np.array([[[{"a": 1}]]], dtype=object), allow_pickle=True), "not a plain numeric"),
        (lambda p: p.write_bytes(b"not numpy at all"), "cannot read as .npy|not a plain numeric"),
    ],
)
def test_bad_files_name_the_file_and_the_reason(tmp_path, make, message):
    path = tmp_path / "bad.npy"
    make(path)
    with pytest.raises(VolVizError, match=message) as err:
        read_grid(path)
    assert str(path) in str(err.value)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.npy")
    with pytest.raises(VolVizError, match="unsupported grid format"):
        read_grid(tmp_path / "x.xyz")


def test_voxel_size_must_be_positive(tmp_path):
    np.save(tmp_path / "g.npy", np.zeros((2, 2, 2)))
    with pytest.raises(VolVizError, match="voxel size"):
        read_grid(tmp_path / "g.npy", voxel_size=0.0)
