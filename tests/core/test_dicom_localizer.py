"""A DICOM localizer: pydicom's own test series dicomdirtests/98892003/MR2 holds three
series, two of them localizers of one slice in each of three orientations. VolViz reads a
series of parallel slices as a volume; such a series is refused saying what it is, with its
orientations as plain numbers (not ``np.float64(1.0)``), and what the user can do instead."""

import shutil
from pathlib import Path

import pytest

from volviz.core.errors import VolVizError
from volviz.core.readers import read_grid


def _mr2_folder() -> str:
    import pydicom.data

    folder = Path(pydicom.data.__file__).parent / "test_files" / "dicomdirtests" / "98892003" / "MR2"
    assert folder.is_dir(), folder
    return str(folder)


@pytest.mark.parametrize("slice_file", ["4950", "6273"])
def test_a_localizer_series_is_refused_saying_what_it_is_and_what_to_do(tmp_path, slice_file):
    folder = tmp_path / "MR2"
    shutil.copytree(_mr2_folder(), folder)
    with pytest.raises(VolVizError) as err:
        read_grid(folder / slice_file, format_name="dicom")
    text = str(err.value)
    assert "np.float64" not in text and "np." not in text, text
    assert "a localizer: 3 slices in 3 orientations" in text, text
    assert "(1, 0, 0)" in text and "(0, 0, -1)" in text, text  # row and column directions, as numbers
    assert "--series-uid" in text and "Series" in text, text  # the reader's real option, as both UIs name it
    assert "one slice" in text, text


def test_one_slice_of_a_localizer_copied_alone_reads_as_a_plane(tmp_path):
    # What the message suggests: a slice in a folder of its own is a series of one.
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(Path(_mr2_folder()) / "4950", alone / "4950")
    (volume,) = read_grid(alone / "4950", format_name="dicom")
    assert volume.shape[2] == 1
