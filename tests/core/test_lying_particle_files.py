"""Particle files whose values are not what they claim: positions stored as strings or
complex numbers (numpy turned the strings into numbers and dropped the imaginary parts), an
HDF5 snapshot with a dataset longer than its Coordinates (skipped: the coordinates may be the
part that is cut short) or a header whose particle count disagrees with them. Written with
numpy and h5py, refused naming the file, the column and the reason."""

import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.particle_readers import read_particles

X = np.arange(4.0)


def _refused(path, match):
    with pytest.raises(VolVizError, match=match) as err:
        read_particles(path)
    assert path.name in str(err.value) and "np." not in str(err.value), str(err.value)
    return str(err.value)


@pytest.mark.parametrize(
    "arrays, column",
    [
        ({"x": X.astype(str), "y": X, "z": X}, "x"),
        ({"x": X, "y": X + 1j, "z": X}, "y"),
        ({"position": np.stack([X, X, X], 1).astype(complex)}, "position"),
        ({"position": np.stack([X, X, X], 1).astype("U8")}, "position"),
        ({"position": np.stack([X, X, X], 1), "m": X + 2j}, "m"),
        ({"position": np.stack([X, X, X], 1), "h": X.astype("S4")}, "h"),
    ],
)
def test_npz_positions_and_roles_that_are_not_real_numbers_are_refused(tmp_path, arrays, column):
    np.savez(tmp_path / "p.npz", **arrays)
    _refused(tmp_path / "p.npz", rf"'{column}'.*(complex|strings|text)")


def test_csv_values_that_are_not_numbers_are_refused_naming_their_column_and_line(tmp_path):
    # numpy's own message counted rows from 0 after the header and columns from 1.
    (tmp_path / "p.csv").write_text("x,y,z,m\n0,1,2,1\n4,5+2j,6,1\n")
    text = _refused(tmp_path / "p.csv", r"column 'y'.*line 3.*'5\+2j'")
    (tmp_path / "q.csv").write_text("x,y,z,m\n'1',2,3,1\n")
    _refused(tmp_path / "q.csv", r"column 'x'.*line 2")
    assert "rows" not in text


@pytest.mark.parametrize("stored", ["complex128", "S8"])
def test_hdf5_coordinates_that_are_not_real_numbers_are_refused(tmp_path, stored):
    import h5py

    with h5py.File(tmp_path / "s.hdf5", "w") as f:
        f.create_group("PartType0")["Coordinates"] = np.stack([X, X, X], 1).astype(stored)
    _refused(tmp_path / "s.hdf5", r"'Coordinates'.*(complex|strings|text)")


@pytest.mark.parametrize("dataset, values", [("Velocities", np.ones((6, 3))), ("ParticleIDs", np.arange(6))])
def test_an_hdf5_dataset_longer_than_the_coordinates_is_refused(tmp_path, dataset, values):
    import h5py

    with h5py.File(tmp_path / "s.hdf5", "w") as f:
        group = f.create_group("PartType0")
        group["Coordinates"] = np.stack([X, X, X], 1)
        group[dataset] = values
    _refused(tmp_path / "s.hdf5", rf"'{dataset}' holds 6 values for 4 particles")


def test_an_hdf5_header_count_that_disagrees_with_the_coordinates_is_refused(tmp_path):
    import h5py

    with h5py.File(tmp_path / "s.hdf5", "w") as f:
        f.create_group("Header").attrs["NumPart_ThisFile"] = np.array([5, 0, 0, 0, 0, 0])
        f.create_group("PartType0")["Coordinates"] = np.stack([X, X, X], 1)
    _refused(tmp_path / "s.hdf5", r"NumPart_ThisFile.* 5 .*'Coordinates' holds 4")
