"""Readers keep vector arrays as vectors: the magnitude Volume ``NAME_magnitude`` carries the
vector (``Volume.vector``), equal to what the format's own library wrote, placed as the same
file's scalar would be; NRRD components turned into RAS as its positions are."""

import nibabel
import nrrd
import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_REL
from volviz.core.errors import VolVizError
from volviz.core.readers import read_grid
from volviz.core.vector_fields import carried_vector

SHAPE = (4, 5, 6)


def _vectors(seed=2):
    return np.random.default_rng(seed).normal(size=(*SHAPE, 3)).astype(np.float32)


def _check(volume, expected, name):
    assert volume.field_name == f"{name}_magnitude" and volume.vector_name == name
    np.testing.assert_array_equal(volume.vector, expected)
    np.testing.assert_allclose(
        volume.data, np.linalg.norm(expected.astype(np.float64), axis=-1), rtol=FLOAT32_ROUNDING_REL
    )
    field = carried_vector(volume)
    assert field.field_name == name and np.array_equal(field.index_to_world, volume.index_to_world)


def test_numpy_vectors(tmp_path):
    v = _vectors()
    np.save(tmp_path / "flow.npy", v)
    _check(read_grid(tmp_path / "flow.npy")[0], v, "flow")
    np.savez(tmp_path / "both.npz", velocity=v, density=v[..., 0])
    volumes = {x.field_name: x for x in read_grid(tmp_path / "both.npz")}
    _check(volumes["velocity_magnitude"], v, "velocity")
    assert volumes["density"].vector is None


@pytest.mark.parametrize("suffix", [".vti", ".vtk"])
def test_vtk_vector_arrays(tmp_path, suffix):
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOLegacy import vtkStructuredPointsWriter
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

    v = _vectors()
    image = vtkImageData()
    image.SetDimensions(*SHAPE)
    image.SetSpacing(0.5, 1.0, 2.0)
    image.SetOrigin(1.0, 2.0, 3.0)
    array = numpy_to_vtk(v.transpose(2, 1, 0, 3).reshape(-1, 3).copy(), deep=True)  # x fastest
    array.SetName("velocity")
    image.GetPointData().SetVectors(array)
    scalar = numpy_to_vtk(v[..., 0].transpose(2, 1, 0).ravel().copy(), deep=True)
    scalar.SetName("vx")
    image.GetPointData().AddArray(scalar)
    writer = vtkXMLImageDataWriter() if suffix == ".vti" else vtkStructuredPointsWriter()
    writer.SetFileName(str(tmp_path / f"flow{suffix}"))
    writer.SetInputData(image)
    if suffix == ".vtk":
        writer.SetFileTypeToBinary()
    writer.Write()
    volumes = {x.field_name: x for x in read_grid(tmp_path / f"flow{suffix}")}
    _check(volumes["velocity_magnitude"], v, "velocity")
    np.testing.assert_array_equal(volumes["vx"].data, v[..., 0])
    np.testing.assert_array_equal(volumes["vx"].index_to_world, volumes["velocity_magnitude"].index_to_world)


@pytest.mark.parametrize("axis", [0, 3])
def test_nrrd_vectors_turned_into_ras(tmp_path, axis):
    """An LPS file with a measurement frame: components frame -> space -> RAS (x, y negated)."""
    v = _vectors()
    frame = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # its vectors as rows (pynrrd's)
    directions = [[0.5, 0, 0], [0, 1.0, 0], [0, 0, 2.0]]
    directions.insert(axis, [np.nan] * 3)
    kinds = ["domain"] * 3
    kinds.insert(axis, "vector")
    placed = {"space": "left-posterior-superior", "space origin": np.array([1.0, 2.0, 3.0]), "space units": ["mm"] * 3}
    header = {**placed, "kinds": kinds, "space directions": np.array(directions), "measurement frame": frame}
    nrrd.write(str(tmp_path / "flow.nrrd"), np.moveaxis(v, -1, axis), header)
    spatial = np.array([d for d in directions if np.isfinite(d[0])])
    nrrd.write(str(tmp_path / "scalar.nrrd"), v[..., 0], {**placed, "space directions": spatial})
    volume = read_grid(tmp_path / "flow.nrrd")[0]
    in_space = v.astype(np.float64) @ frame  # v_space = sum_c v_c frame[c]
    _check(volume, (in_space * [-1.0, -1.0, 1.0]).astype(np.float32), "flow")
    np.testing.assert_array_equal(volume.index_to_world, read_grid(tmp_path / "scalar.nrrd")[0].index_to_world)


def test_nifti_vector_image(tmp_path):
    v = _vectors()
    affine = np.array([[0, -2.0, 0, 10], [2.0, 0, 0, -5], [0, 0, 3.0, 1], [0, 0, 0, 1]])
    image = nibabel.Nifti1Image(v[:, :, :, None, :], affine)
    image.header.set_intent("vector")
    image.header.set_xyzt_units("mm")
    nibabel.save(image, tmp_path / "flow.nii.gz")
    nibabel.save(nibabel.Nifti1Image(v[..., 0], affine, image.header.copy()), tmp_path / "scalar.nii.gz")
    volume = read_grid(tmp_path / "flow.nii.gz")[0]
    _check(volume, v, "flow")
    np.testing.assert_array_equal(volume.index_to_world, read_grid(tmp_path / "scalar.nii.gz")[0].index_to_world)


def test_a_non_finite_component_is_refused_naming_the_voxel_or_masked(tmp_path):
    v = _vectors()
    v[1, 2, 3, 1] = np.nan
    np.save(tmp_path / "bad.npy", v)
    with pytest.raises(VolVizError, match=r"bad\.npy.*\(1, 2, 3\) is not finite"):
        read_grid(tmp_path / "bad.npy")
    volume = read_grid(tmp_path / "bad.npy", nonfinite="mask")[0]
    assert volume.masked_voxels == 1 and not volume.vector[1, 2, 3].any() and volume.data[1, 2, 3] == 0
