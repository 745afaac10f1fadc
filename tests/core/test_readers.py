"""Reading .npy grids: placement, dtypes, and clear errors for bad files."""

from pathlib import Path

import numpy as np
import pytest

from tolerances import (
    AFFINE_IN_METRES_ZERO_ABS,
    FLOAT32_ROUNDING_ABS,
    FLOAT32_ROUNDING_REL,
    FLOAT64_ROUNDING_ABS,
    FLOAT64_ROUNDING_REL,
    READER_WORLD_ABS,
)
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


def test_files_that_state_their_units_are_placed_in_metres(tmp_path):
    # A NIfTI header in millimetres (nibabel's own test MRI) and an NRRD with "space units"
    # in micrometres: placed in metres, the unit and factor reported; a scale given wins.
    import shutil

    import nibabel
    import nrrd

    from volviz.core.readers.placement import length_unit_scale

    source = Path(nibabel.__file__).parent / "tests" / "data" / "anatomical.nii"
    shutil.copy(source, tmp_path / "anatomical.nii")
    image = nibabel.load(source)
    assert image.header.get_xyzt_units()[0] == "mm"
    (brain,) = read_grid(tmp_path / "anatomical.nii")
    np.testing.assert_allclose(brain.index_to_world[:3], 1e-3 * image.affine[:3], rtol=0, atol=FLOAT64_ROUNDING_ABS)
    assert (brain.length_unit, brain.world_scale) == ("mm", 1e-3)
    extent = np.ptp(brain.world_corners(), axis=0)
    assert (extent < 0.1).all()  # a brain is centimetres across, not 66 m
    (given,) = read_grid(tmp_path / "anatomical.nii", scale=0.01)
    np.testing.assert_allclose(given.index_to_world[:3], 0.01 * image.affine[:3], rtol=0, atol=FLOAT64_ROUNDING_ABS)

    header = {
        "space": "right-anterior-superior",
        "space directions": np.diag([2.0, 3.0, 4.0]),
        "space origin": np.array([10.0, 0.0, 0.0]),
        "space units": ["um", "um", "um"],
    }
    nrrd.write(str(tmp_path / "cells.nrrd"), np.ones((3, 4, 5), np.float32), header)
    (cells,) = read_grid(tmp_path / "cells.nrrd")
    np.testing.assert_allclose(np.diag(cells.index_to_world)[:3], [2e-6, 3e-6, 4e-6], rtol=FLOAT64_ROUNDING_REL)
    np.testing.assert_allclose(cells.index_to_world[:3, 3], [1e-5, 0.0, 0.0], rtol=FLOAT64_ROUNDING_REL)
    assert cells.length_unit == "um" and length_unit_scale("micron") == 1e-6
    # Numbers without a unit are metres, and say so.
    np.save(tmp_path / "plain.npy", np.ones((2, 2, 2)))
    (plain,) = read_grid(tmp_path / "plain.npy", voxel_size=0.5)
    assert (plain.length_unit, plain.world_scale) == ("", 1.0) and plain.voxel_size == (0.5, 0.5, 0.5)


@pytest.mark.parametrize(
    "files",
    [
        ("test.mgz",),
        ("minc1_1_scale.mnc",),
        ("minc2_1_scale.mnc",),
        ("phantom_EPI_asc_CLEAR_2_1.PAR", "phantom_EPI_asc_CLEAR_2_1.REC"),
        ("example4d+orig.HEAD", "example4d+orig.BRIK.gz"),
        ("example_nifti2.nii.gz",),
    ],
    ids=["mgz", "minc1", "minc2", "parrec", "afni", "nifti2"],
)
def test_every_nibabel_format_reads_as_nibabel_places_it_in_metres(tmp_path, files):
    # nibabel's own test files, recognised by their extension alone: the data as nibabel
    # reads it (the first volume of a 4D one), placed by its affine, millimetres to metres.
    import shutil

    import nibabel

    data_dir = Path(nibabel.__file__).parent / "tests" / "data"
    for name in files:
        shutil.copy(data_dir / name, tmp_path / name)
    image = nibabel.load(data_dir / files[0])
    expected = np.asanyarray(image.dataobj)
    expected = expected[..., 0] if expected.ndim == 4 else expected
    (volume,) = read_grid(tmp_path / files[0])
    np.testing.assert_allclose(
        volume.data, expected.astype(np.float32), rtol=FLOAT32_ROUNDING_REL, atol=FLOAT32_ROUNDING_ABS
    )
    unit = volume.length_unit
    assert unit in ("mm", "") and volume.world_scale == (1e-3 if unit == "mm" else 1.0)
    np.testing.assert_allclose(
        volume.index_to_world[:3],
        volume.world_scale * image.affine[:3],
        rtol=FLOAT64_ROUNDING_REL,
        atol=AFFINE_IN_METRES_ZERO_ABS,
    )


@pytest.mark.parametrize("name", ["example4d.nii.gz", "functional.nii", "minc1_4d.mnc", "minc2-4d-d.mnc"])
def test_nibabels_4d_files_are_time_series(name):
    """nibabel's own 4D test files: ``time_steps`` is the time axis (the fourth; MINC's
    first, ``time`` before its space dimensions), each step is that volume as nibabel reads
    it, placed by nibabel's affine (millimetres to metres), and the file is a series of
    that many steps."""
    import nibabel

    from volviz.core.time_series import find_series

    path = Path(nibabel.__file__).parent / "tests" / "data" / name
    image = nibabel.load(path)
    minc = name.endswith(".mnc")
    steps = image.shape[0 if minc else 3]
    assert steps > 1
    (first,) = read_grid(path)
    assert (first.time_step, first.time_steps) == (0, steps)
    (last,) = read_grid(path, time_step=steps - 1)
    expected = np.asanyarray(image.dataobj[steps - 1] if minc else image.dataobj[..., steps - 1])
    np.testing.assert_allclose(
        last.data, expected.astype(np.float32), rtol=FLOAT32_ROUNDING_REL, atol=FLOAT32_ROUNDING_ABS
    )
    np.testing.assert_allclose(
        last.index_to_world[:3],
        last.world_scale * image.affine[:3],
        rtol=FLOAT64_ROUNDING_REL,
        atol=AFFINE_IN_METRES_ZERO_ABS,
    )
    assert last.world_scale == (1e-3 if minc else last.world_scale)
    assert [step.part for step in find_series(path)] == list(range(steps))


def test_a_nibabel_header_without_its_data_is_refused_naming_the_file(tmp_path):
    import shutil

    import nibabel

    shutil.copy(Path(nibabel.__file__).parent / "tests" / "data" / "analyze.hdr", tmp_path / "scan.hdr")
    with pytest.raises(VolVizError, match="unreadable voxel data") as err:
        read_grid(tmp_path / "scan.hdr")
    assert str(tmp_path / "scan.hdr") in str(err.value) and "scan.img" in str(err.value)
    # A Philips .PAR without its .REC names the .REC (it said "file not found" of the .PAR).
    shutil.copy(Path(nibabel.__file__).parent / "tests" / "data" / "T1.PAR", tmp_path / "T1.PAR")
    with pytest.raises(VolVizError, match="its data file T1.REC is missing") as err:
        read_grid(tmp_path / "T1.PAR")
    assert str(tmp_path / "T1.PAR") in str(err.value)
    (tmp_path / "junk.mgz").write_bytes(b"not an mgz file at all")
    with pytest.raises(VolVizError, match="junk.mgz"):
        read_grid(tmp_path / "junk.mgz")


def test_a_folder_of_dicom_files_is_recognised_without_a_format(tmp_path):
    # pydicom's own test data: a CT slice, copied without its extension into a folder.
    import shutil

    from pydicom.data import get_testdata_file

    folder = tmp_path / "series"
    folder.mkdir()
    shutil.copy(get_testdata_file("CT_small.dcm"), folder / "IM0001")
    (volume,) = read_grid(folder)
    (named,) = read_grid(folder, format_name="dicom")
    np.testing.assert_array_equal(volume.data, named.data)
    assert volume.length_unit == "mm" and volume.shape[:2] == (128, 128)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(VolVizError, match="unsupported grid format"):
        read_grid(empty)


@pytest.mark.parametrize("name", ["rtdose.dcm", "rtdose_rle.dcm", "rtdose_expb.dcm"])
def test_pydicoms_rt_dose_grids_read_as_3d_doses(tmp_path, name):
    """pydicom's own RT dose files (15 frames of 10 x 10; plain, RLE-compressed, big endian):
    frame k lies GridFrameOffsetVector[k] along the normal from ImagePositionPatient, its
    values are the stored pixels times DoseGridScaling, in DoseUnits; placed like a series
    (LPS millimetres to RAS metres). The oracle is pydicom's own dataset."""
    import shutil

    import pydicom
    from pydicom.data import get_testdata_file

    shutil.copy(get_testdata_file(name), tmp_path / name)
    ds = pydicom.dcmread(tmp_path / name)
    (volume,) = read_grid(tmp_path / name)
    assert (volume.field_name, volume.units) == ("dose", str(ds.DoseUnits))
    frames = int(ds.NumberOfFrames)
    offsets = np.array([float(o) for o in ds.GridFrameOffsetVector])
    order = np.argsort(offsets)
    expected = ds.pixel_array.astype(np.float64) * float(ds.DoseGridScaling)
    assert volume.shape == (int(ds.Columns), int(ds.Rows), frames)
    for k, frame in enumerate(order):
        np.testing.assert_allclose(volume.data[:, :, k], expected[frame].T, rtol=FLOAT32_ROUNDING_REL)
    row, column = np.array(ds.ImageOrientationPatient[:3], float), np.array(ds.ImageOrientationPatient[3:], float)
    normal = np.cross(row, column)
    dr, dc = (float(v) for v in ds.PixelSpacing)
    for i, j, k in ((0, 0, 0), (3, 7, frames - 1), (9, 2, 5)):
        lps = (
            np.array(ds.ImagePositionPatient, float)
            + i * dc * row
            + j * dr * column
            + (offsets[order[k]] - offsets[0]) * normal
        )
        want = np.array([-lps[0], -lps[1], lps[2]]) * 1e-3
        np.testing.assert_allclose(volume.index_to_world_points([(i, j, k)])[0], want, rtol=0, atol=READER_WORLD_ABS)


def test_one_instance_saved_in_several_transfer_syntaxes_reads_given_any_of_them(tmp_path):
    """pydicom's MR_small in one folder as it ships: the same SOPInstanceUID explicit and
    implicit VR, big endian, RLE, JPEG 2000 lossless and padded. Given any one, the series
    is that one instance (it was refused: each "lies at the same position as" the others),
    its pixels as pydicom decodes that file, rescaled; and a folder of them is one slice."""
    import shutil

    import pydicom
    from pydicom.data import get_testdata_file

    names = ["MR_small.dcm", "MR_small_implicit.dcm", "MR_small_bigendian.dcm", "MR_small_RLE.dcm"]
    names += ["MR_small_jp2klossless.dcm", "MR_small_padded.dcm"]
    for name in names:
        shutil.copy(get_testdata_file(name), tmp_path / name)
    for name in names:
        ds = pydicom.dcmread(tmp_path / name)
        expected = ds.pixel_array.astype(np.float64) * float(ds.get("RescaleSlope", 1)) + float(
            ds.get("RescaleIntercept", 0)
        )
        (volume,) = read_grid(tmp_path / name)
        assert volume.shape == (int(ds.Columns), int(ds.Rows), 1), name
        np.testing.assert_allclose(volume.data[:, :, 0], expected.T, rtol=FLOAT32_ROUNDING_REL, err_msg=name)
    (folder,) = read_grid(tmp_path, format_name="dicom")
    assert folder.shape == (64, 64, 1)


def test_a_dicom_file_with_a_bad_frame_count_is_refused_naming_it(tmp_path):
    """pydicom's badVR.dcm: NumberOfFrames is not a number (an error, not a traceback), and
    a good file beside it in the folder still reads."""
    import shutil

    from pydicom.data import get_testdata_file

    shutil.copy(get_testdata_file("badVR.dcm"), tmp_path / "badVR.dcm")
    shutil.copy(get_testdata_file("CT_small.dcm"), tmp_path / "CT_small.dcm")
    with pytest.raises(VolVizError, match="NumberOfFrames .* is not a number") as err:
        read_grid(tmp_path / "badVR.dcm")
    assert "badVR.dcm" in str(err.value)
    (volume,) = read_grid(tmp_path / "CT_small.dcm")
    assert volume.field_name == "HU"


def _enhanced_mr(path, positions, slopes):
    """An enhanced MR file written with pydicom: frames of 4 x 5 pixels (frame k holds
    10 k + its pixel index), a shared orientation and spacing, per-frame positions and
    rescale slopes."""
    import pydicom
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.sequence import Sequence
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid

    rows, columns, frames = 4, 5, len(positions)
    pixels = np.stack([10 * k + np.arange(rows * columns).reshape(rows, columns) for k in range(frames)])
    meta = FileMetaDataset()
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    meta.MediaStorageSOPClassUID = pydicom.uid.EnhancedMRImageStorage
    meta.MediaStorageSOPInstanceUID = generate_uid()
    ds = Dataset()
    ds.file_meta = meta
    ds.SOPClassUID, ds.SOPInstanceUID = meta.MediaStorageSOPClassUID, meta.MediaStorageSOPInstanceUID
    ds.SeriesInstanceUID, ds.Modality = generate_uid(), "MR"
    ds.Rows, ds.Columns, ds.NumberOfFrames = rows, columns, frames
    ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 0
    ds.PixelData = pixels.astype(np.uint16).tobytes()
    shared = Dataset()
    measures, orientation = Dataset(), Dataset()
    measures.PixelSpacing = [0.8, 0.5]  # between rows, between columns
    orientation.ImageOrientationPatient = [0, 1, 0, 0, 0, -1]  # sagittal: rows along y, columns along -z
    shared.PixelMeasuresSequence, shared.PlaneOrientationSequence = Sequence([measures]), Sequence([orientation])
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    per_frame = []
    for position, slope in zip(positions, slopes, strict=True):
        item, plane, transform = Dataset(), Dataset(), Dataset()
        plane.ImagePositionPatient = list(position)
        transform.RescaleSlope, transform.RescaleIntercept = slope, -1.0
        item.PlanePositionSequence, item.PixelValueTransformationSequence = Sequence([plane]), Sequence([transform])
        per_frame.append(item)
    ds.PerFrameFunctionalGroupsSequence = Sequence(per_frame)
    ds.save_as(path, enforce_file_format=True)
    return pixels


def test_an_enhanced_multiframe_image_is_placed_frame_by_frame(tmp_path):
    """Frames stored out of order (x = 2, 0, 1 mm): sorted along the normal (rows along +y,
    columns along -z: the normal is -x, so x = 2, 1, 0), each rescaled by its own slope,
    placed by its own position (LPS mm to RAS m)."""
    positions = [(2.0, 10.0, 20.0), (0.0, 10.0, 20.0), (1.0, 10.0, 20.0)]
    slopes = [2.0, 1.0, 0.5]
    pixels = _enhanced_mr(tmp_path / "enhanced.dcm", positions, slopes)
    (volume,) = read_grid(tmp_path / "enhanced.dcm")
    assert volume.shape == (5, 4, 3)
    for k, frame in enumerate((0, 2, 1)):  # sorted along the normal, -x
        np.testing.assert_allclose(volume.data[:, :, k], (pixels[frame] * slopes[frame] - 1.0).T)
    # voxel (column 3, row 2, frame k): LPS (2 - k, 10 + 3 * 0.5, 20 - 2 * 0.8) mm
    for k in range(3):
        want = np.array([-(2.0 - k), -(10 + 3 * 0.5), 20 - 2 * 0.8]) * 1e-3
        np.testing.assert_allclose(volume.index_to_world_points([(3, 2, k)])[0], want, atol=FLOAT64_ROUNDING_ABS)
