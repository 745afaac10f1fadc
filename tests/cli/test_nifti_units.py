"""A NIfTI header that states no spatial unit (``xyzt_units`` 0) is placed in millimetres, as
NIfTI's readers take it (FSL, nibabel's users, ITK), and ``info`` says so; one that states a
unit is placed in it, and a scale given wins over both."""

from pathlib import Path

import numpy as np
import pytest

from tolerances import AFFINE_IN_METRES_ZERO_ABS, FLOAT64_ROUNDING_REL
from volviz.core.readers import read_grid

NOTE = "no unit stated: taken as mm, as NIfTI readers do"


def _standard() -> Path:
    """nibabel's own standard.nii.gz, whose header states no unit."""
    import nibabel

    return Path(nibabel.__file__).parent / "tests" / "data" / "standard.nii.gz"


def test_nibabels_standard_nifti_states_no_unit_and_is_placed_in_millimetres():
    import nibabel

    image = nibabel.load(_standard())
    assert image.header.get_xyzt_units()[0] == "unknown"
    (volume,) = read_grid(_standard())
    assert (volume.length_unit, volume.world_scale, volume.placement_note) == ("mm", 1e-3, NOTE)
    np.testing.assert_allclose(
        volume.index_to_world[:3], 1e-3 * image.affine[:3], rtol=FLOAT64_ROUNDING_REL, atol=AFFINE_IN_METRES_ZERO_ABS
    )
    assert volume.stats().as_dict()["placement_note"] == NOTE


def test_a_written_nifti_without_a_unit_is_millimetres_one_with_a_unit_is_in_it(tmp_path):
    import nibabel

    data = np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6)
    affine = np.diag([2.0, 2.0, 3.0, 1.0])
    affine[:3, 3] = (10.0, -20.0, 5.0)
    nibabel.save(nibabel.Nifti1Image(data, affine), tmp_path / "none.nii.gz")
    assert nibabel.load(tmp_path / "none.nii.gz").header["xyzt_units"] == 0
    (volume,) = read_grid(tmp_path / "none.nii.gz")
    assert (volume.length_unit, volume.placement_note) == ("mm", NOTE)
    assert volume.voxel_size == pytest.approx((2e-3, 2e-3, 3e-3), rel=FLOAT64_ROUNDING_REL)
    np.testing.assert_allclose(volume.index_to_world[:3, 3], [0.01, -0.02, 0.005], rtol=FLOAT64_ROUNDING_REL)
    # A scale given is the metres per file unit: nothing is taken.
    (given,) = read_grid(tmp_path / "none.nii.gz", scale=1.0)
    assert (given.world_scale, given.placement_note) == (1.0, "") and given.voxel_size == (2.0, 2.0, 3.0)
    # A header that states metres (or micrometres) is placed in them.
    for unit, scale in (("meter", 1.0), ("micron", 1e-6)):
        image = nibabel.Nifti1Image(data, affine)
        image.header.set_xyzt_units(unit)
        nibabel.save(image, tmp_path / f"{unit}.nii")
        (stated,) = read_grid(tmp_path / f"{unit}.nii")
        assert (stated.world_scale, stated.placement_note) == (scale, "")


def test_info_says_the_unit_was_taken_as_millimetres(addon, capsys):
    main = addon.cli.command_line.main
    assert main(["info", str(_standard())]) == 0
    text = capsys.readouterr().out
    assert NOTE in text and "x0.01; placed 10x its size" in text, text
