"""Grid readers for NRRD, raw, VTK image data, NIfTI, TIFF and PNG stacks, and DICOM series.

Each format: a round trip through the format's own library (values equal to
what the library reads back, and at the right [i, j, k]), the file's
placement (a marked voxel lands at the world point it was put at), and bad
input failing with the file and the reason.
"""

import struct
import sys
import zlib

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_REL, FLOAT64_ROUNDING_REL, READER_WORLD_ABS
from volviz.core.errors import VolVizError
from volviz.core.readers import format_for, read_grid

SHAPE = (5, 4, 3)  # nx, ny, nz: asymmetric, so a swapped axis changes the shape
MARK = (4, 1, 2)  # the marked voxel (i, j, k)
MARK_VALUE = 100


def marked_grid(dtype, shape=SHAPE) -> np.ndarray:
    """[x, y, z] array whose every voxel differs (i + 5 j + 20 k, offset for signed types), one marked."""
    data = np.arange(np.prod(shape)).reshape(shape, order="F")
    if np.dtype(dtype).kind in "if":
        data = data - 30
    data = data.astype(dtype)
    data[MARK] = MARK_VALUE
    return data


def assert_names(err, path):
    assert str(path) in str(err.value)


def only(volumes):
    assert len(volumes) == 1
    return volumes[0]


def lps_to_ras(point):
    x, y, z = point
    return np.array([-x, -y, z])


# --------------------------------------------------------------------------------------------------- NRRD

NRRD_HEADER = "NRRD0004\ntype: {type}\ndimension: {dimension}\nsizes: {sizes}\nendian: little\nencoding: raw\n{extra}\n"


def write_nrrd_text(path, data_bytes=b"", type="int16", dimension=3, sizes="5 4 3", extra=""):
    header = NRRD_HEADER.format(type=type, dimension=dimension, sizes=sizes, extra=extra)
    path.write_bytes(header.encode() + data_bytes)
    return path


@pytest.mark.parametrize("dtype", ["uint8", "int16", "uint16", "int32", "float32", "float64"])
@pytest.mark.parametrize("name, options", [("g.nrrd", {}), ("g.nhdr", {"detached_header": True})])
def test_nrrd_round_trip(tmp_path, dtype, name, options):
    import nrrd

    path = tmp_path / name
    nrrd.write(str(path), marked_grid(dtype), **options)
    volume = only(read_grid(path))
    expected, _ = nrrd.read(str(path))
    assert volume.shape == SHAPE and volume.field_name == "g"
    np.testing.assert_array_equal(volume.data.astype(np.float64), expected.astype(np.float64))
    assert volume.data[MARK] == MARK_VALUE


def test_nrrd_first_axis_is_the_fastest_and_is_x(tmp_path):
    # Hand-written file, not pynrrd's writer: value n is stored n-th, NRRD's first axis fastest.
    path = write_nrrd_text(tmp_path / "g.nrrd", np.arange(60, dtype="<i2").tobytes())
    volume = only(read_grid(path))
    i, j, k = np.indices(SHAPE)
    np.testing.assert_array_equal(volume.data, i + 5 * j + 20 * k)


@pytest.mark.parametrize("space", ["left-posterior-superior", "LPS", "right-anterior-superior"])
def test_nrrd_space_directions_and_origin_place_the_voxel(tmp_path, space):
    import nrrd

    # Axis 0 steps 2 along +y, axis 1 steps 0.5 along -x, axis 2 steps 3 along +z: rotated and anisotropic.
    directions = np.array([[0.0, 2.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 3.0]])
    origin = np.array([10.0, -20.0, 30.0])
    path = tmp_path / "g.nrrd"
    nrrd.write(
        str(path), marked_grid("int16"), {"space": space, "space directions": directions, "space origin": origin}
    )
    volume = only(read_grid(path))
    in_file_space = origin + np.asarray(MARK) @ directions
    expected = in_file_space if space.startswith("right") else lps_to_ras(in_file_space)
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], expected, rtol=0, atol=READER_WORLD_ABS)
    assert volume.data[MARK] == MARK_VALUE


def test_nrrd_without_space_uses_spacings_or_unit_voxels(tmp_path):
    path = write_nrrd_text(tmp_path / "s.nrrd", bytes(120), extra="spacings: 0.5 2 nan\n")
    np.testing.assert_allclose(only(read_grid(path)).index_to_world_points([MARK])[0], [2.0, 2.0, 2.0])
    path = write_nrrd_text(tmp_path / "u.nrrd", bytes(120))
    np.testing.assert_allclose(only(read_grid(path)).index_to_world, np.eye(4))


def test_nrrd_user_placement_keeps_the_directions(tmp_path):
    import nrrd

    path = tmp_path / "g.nrrd"
    directions = np.array([[0.0, 2.0, 0.0], [-0.5, 0.0, 0.0], [0.0, 0.0, 3.0]])
    nrrd.write(str(path), marked_grid("int16"), {"space": "RAS", "space directions": directions})
    volume = only(read_grid(path, voxel_size=0.1, origin=(1.0, 2.0, 3.0)))
    expected = np.array([1.0, 2.0, 3.0]) + 0.1 * (np.asarray(MARK) @ (directions / [[2.0], [0.5], [3.0]]))
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], expected, rtol=0, atol=READER_WORLD_ABS)


def test_nrrd_truncated_data(tmp_path):
    path = write_nrrd_text(tmp_path / "t.nrrd", bytes(119))
    with pytest.raises(VolVizError, match="truncated: sizes .* need 120 bytes") as err:
        read_grid(path)
    assert_names(err, path)


def test_nrrd_sizes_do_not_match_the_data(tmp_path):
    path = write_nrrd_text(tmp_path / "t.nrrd", bytes(122))
    with pytest.raises(VolVizError, match="sizes do not match the data") as err:
        read_grid(path)
    assert_names(err, path)


def test_nrrd_truncated_gzip_data(tmp_path):
    import nrrd

    path = tmp_path / "t.nrrd"
    nrrd.write(str(path), marked_grid("float32"))
    path.write_bytes(path.read_bytes()[:-20])
    with pytest.raises(VolVizError, match="truncated: sizes .* need 240 bytes of data, its gzip stream holds") as err:
        read_grid(path)
    assert_names(err, path)


def test_nrrd_header_claiming_a_trillion_voxels_fails_before_reading(tmp_path):
    path = write_nrrd_text(tmp_path / "big.nrrd", bytes(16), sizes="10000 10000 10000")
    with pytest.raises(VolVizError, match=r"1e\+12 voxels, more than the limit") as err:
        read_grid(path)
    assert_names(err, path)


def test_nrrd_nan_refused_or_masked(tmp_path):
    import nrrd

    data = marked_grid("float32")
    data[0, 2, 1] = np.nan
    nrrd.write(str(tmp_path / "n.nrrd"), data)
    with pytest.raises(VolVizError, match=r"voxel \(0, 2, 1\) is not finite") as err:
        read_grid(tmp_path / "n.nrrd")
    assert_names(err, tmp_path / "n.nrrd")
    volume = only(read_grid(tmp_path / "n.nrrd", nonfinite="mask"))
    assert volume.masked_voxels == 1 and volume.data[0, 2, 1] == 0 and volume.data[MARK] == MARK_VALUE


@pytest.mark.parametrize("type, message", [("complex", "unknown NRRD type 'complex'"), ("block", "unsupported dtype")])
def test_nrrd_unknown_type(tmp_path, type, message):
    path = write_nrrd_text(tmp_path / "t.nrrd", bytes(120), type=type, extra="block size: 2\n")
    with pytest.raises(VolVizError, match=message) as err:
        read_grid(path)
    assert_names(err, path)


@pytest.mark.parametrize("dimension, sizes", [(2, "5 4"), (4, "3 5 4 3")])
def test_nrrd_not_3d(tmp_path, dimension, sizes):
    path = write_nrrd_text(tmp_path / "t.nrrd", bytes(360), dimension=dimension, sizes=sizes)
    with pytest.raises(VolVizError, match="expected 3D data") as err:
        read_grid(path)
    assert_names(err, path)


def test_nrrd_data_over_several_files_and_missing_fields(tmp_path):
    path = write_nrrd_text(tmp_path / "m.nhdr", extra="data file: slice%03d.raw 0 2 1 2\n")
    with pytest.raises(VolVizError, match="data split over several files") as err:
        read_grid(path)
    assert_names(err, path)
    (tmp_path / "f.nrrd").write_bytes(b"NRRD0004\ndimension: 3\nsizes: 5 4 3\nencoding: raw\n\n" + bytes(60))
    with pytest.raises(VolVizError, match="type: the header has no type") as err:
        read_grid(tmp_path / "f.nrrd")
    assert_names(err, tmp_path / "f.nrrd")


def test_nrrd_missing_file_data_file_and_bad_header(tmp_path):
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.nrrd")
    path = write_nrrd_text(tmp_path / "d.nhdr", extra="data file: gone.raw\n")
    with pytest.raises(VolVizError, match="data file .*gone.raw.* not found") as err:
        read_grid(path)
    assert_names(err, path)
    (tmp_path / "bad.nrrd").write_bytes(b"not an nrrd file\n")
    with pytest.raises(VolVizError, match="unreadable NRRD header") as err:
        read_grid(tmp_path / "bad.nrrd")
    assert_names(err, tmp_path / "bad.nrrd")


# ---------------------------------------------------------------------------------------------------- raw


@pytest.mark.parametrize(
    "dtype, byte_order",
    [("uint8", "little"), ("int16", "big"), ("uint16", "little"), ("float32", "big"), ("float64", "little")],
)
@pytest.mark.parametrize("order", ["x-fastest", "z-fastest"])
def test_raw_round_trip(tmp_path, dtype, byte_order, order):
    data = marked_grid(np.dtype(dtype).newbyteorder("<" if byte_order == "little" else ">"))
    path = tmp_path / "g.raw"
    with open(path, "wb") as out:
        out.write(b"H" * 7)
        # numpy's tofile writes C order: z fastest for an [x, y, z] array; its transpose for x fastest.
        (data if order == "z-fastest" else data.T).tofile(out)
    volume = only(read_grid(path, shape=SHAPE, dtype=dtype, byte_order=byte_order, header_bytes=7, order=order))
    stored = np.fromfile(path, dtype=data.dtype, offset=7)
    expected = stored.reshape(SHAPE) if order == "z-fastest" else stored.reshape(SHAPE[::-1]).T
    np.testing.assert_array_equal(volume.data.astype(np.float64), expected.astype(np.float64))
    assert volume.data[MARK] == MARK_VALUE and volume.field_name == "g"


def test_raw_placement_is_the_users(tmp_path):
    marked_grid("uint8").T.tofile(tmp_path / "g.bin")
    volume = only(
        read_grid(tmp_path / "g.bin", shape=SHAPE, dtype="uint8", voxel_size=(0.5, 2.0, 0.25), origin=(1.0, 2.0, 3.0))
    )
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], [3.0, 4.0, 3.5], rtol=0, atol=READER_WORLD_ABS)


@pytest.mark.parametrize(
    "options, message",
    [({"dtype": "uint8"}, "give shape"), ({"shape": SHAPE}, "give dtype"), ({}, "give shape and dtype")],
)
def test_raw_needs_shape_and_dtype(tmp_path, options, message):
    (tmp_path / "g.raw").write_bytes(bytes(60))
    with pytest.raises(VolVizError, match=message) as err:
        read_grid(tmp_path / "g.raw", **options)
    assert_names(err, tmp_path / "g.raw")


def test_raw_truncated(tmp_path):
    (tmp_path / "g.raw").write_bytes(bytes(119))
    with pytest.raises(VolVizError, match="truncated: .* need 120 bytes, the file has 119") as err:
        read_grid(tmp_path / "g.raw", shape=SHAPE, dtype="uint16")
    assert_names(err, tmp_path / "g.raw")


def test_raw_size_does_not_match(tmp_path):
    (tmp_path / "g.raw").write_bytes(bytes(121))
    with pytest.raises(VolVizError, match="the file has 121 bytes but .* make 120: shape, dtype") as err:
        read_grid(tmp_path / "g.raw", shape=SHAPE, dtype="uint16")
    assert_names(err, tmp_path / "g.raw")


def test_raw_trillion_voxels_fail_before_reading(tmp_path):
    (tmp_path / "g.raw").write_bytes(bytes(16))
    with pytest.raises(VolVizError, match=r"1e\+12 voxels, more than the limit") as err:
        read_grid(tmp_path / "g.raw", shape=(10000, 10000, 10000), dtype="uint8")
    assert_names(err, tmp_path / "g.raw")


def test_raw_nan_refused_or_masked(tmp_path):
    data = marked_grid("float32")
    data[3, 0, 1] = np.inf
    data.T.tofile(tmp_path / "g.raw")
    with pytest.raises(VolVizError, match=r"voxel \(3, 0, 1\) is not finite") as err:
        read_grid(tmp_path / "g.raw", shape=SHAPE, dtype="float32")
    assert_names(err, tmp_path / "g.raw")
    volume = only(read_grid(tmp_path / "g.raw", shape=SHAPE, dtype="float32", nonfinite="mask"))
    assert volume.masked_voxels == 1 and volume.data[3, 0, 1] == 0


@pytest.mark.parametrize("dtype, message", [("uint17", "unknown dtype 'uint17'"), ("complex64", "unsupported dtype")])
def test_raw_unknown_dtype(tmp_path, dtype, message):
    (tmp_path / "g.raw").write_bytes(bytes(480))
    with pytest.raises(VolVizError, match=message) as err:
        read_grid(tmp_path / "g.raw", shape=SHAPE, dtype=dtype)
    assert_names(err, tmp_path / "g.raw")


def test_raw_not_3d_missing_file_and_bad_options(tmp_path):
    (tmp_path / "g.raw").write_bytes(bytes(20))
    with pytest.raises(VolVizError, match="expected a 3D shape"):
        read_grid(tmp_path / "g.raw", shape=(5, 4), dtype="uint8")
    with pytest.raises(VolVizError, match="byte_order must be one of"):
        read_grid(tmp_path / "g.raw", shape=(5, 4, 1), dtype="uint8", byte_order="middle")
    with pytest.raises(VolVizError, match="order must be one of"):
        read_grid(tmp_path / "g.raw", shape=(5, 4, 1), dtype="uint8", order="y-fastest")
    with pytest.raises(VolVizError, match="header_bytes must be an integer >= 0"):
        read_grid(tmp_path / "g.raw", shape=(5, 4, 1), dtype="uint8", header_bytes=-1)
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.raw", shape=SHAPE, dtype="uint8")


# ------------------------------------------------------------------------------------------------ VTK image


def vtk_image(
    arrays, *, extent_min=(0, 0, 0), spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), direction=None, cell_arrays=None
):
    """vtkImageData of SHAPE points with the given [x, y, z] point-data arrays (name -> array)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData

    image = vtkImageData()
    image.SetExtent(*(v for a in range(3) for v in (extent_min[a], extent_min[a] + SHAPE[a] - 1)))
    image.SetSpacing(*spacing)
    image.SetOrigin(*origin)
    if direction is not None:
        image.SetDirectionMatrix(*np.asarray(direction, dtype=np.float64).ravel())
    for target, named in ((image.GetPointData(), arrays), (image.GetCellData(), cell_arrays or {})):
        for name, values in named.items():
            # VTK points are x fastest: Fortran order of the [x, y, z] array (components last).
            flat = values.reshape(-1, *values.shape[3:], order="F") if values.ndim == 3 else values
            array = numpy_to_vtk(np.ascontiguousarray(flat), deep=True)
            array.SetName(name)
            target.AddArray(array)
    return image


def write_vti(path, image):
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

    writer = vtkXMLImageDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    assert writer.Write() == 1
    return path


def write_legacy(path, image, binary=False):
    from vtkmodules.vtkIOLegacy import vtkStructuredPointsWriter

    writer = vtkStructuredPointsWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    if binary:
        writer.SetFileTypeToBinary()
    assert writer.Write() == 1
    return path


def vtk_reads_back(path, name):
    """The array as vtk's own reader gives it, as [x, y, z]."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOLegacy import vtkStructuredPointsReader
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader

    reader = vtkXMLImageDataReader() if path.suffix == ".vti" else vtkStructuredPointsReader()
    reader.SetFileName(str(path))
    reader.Update()
    values = vtk_to_numpy(reader.GetOutput().GetPointData().GetArray(name))
    return values.reshape(SHAPE, order="F") if values.ndim == 1 else values.reshape(*SHAPE, -1, order="F")


@pytest.mark.parametrize("writer", ["vti", "legacy_ascii", "legacy_binary"])
def test_vtk_image_round_trip_every_point_array(tmp_path, writer):
    rng = np.random.default_rng(7)
    velocity = rng.normal(size=(int(np.prod(SHAPE)), 3))
    image = vtk_image(
        {
            "count": marked_grid("uint16"),
            "rho": marked_grid("int16"),
            "temperature": marked_grid("float32"),
            "velocity": velocity,
        }
    )
    if writer == "vti":
        path = write_vti(tmp_path / "g.vti", image)
    else:
        path = write_legacy(tmp_path / "g.vtk", image, binary=writer == "legacy_binary")
    volumes = {v.field_name: v for v in read_grid(path)}
    assert sorted(volumes) == ["count", "rho", "temperature", "velocity_magnitude"]
    for name in ("count", "rho", "temperature"):
        np.testing.assert_array_equal(
            volumes[name].data.astype(np.float64), vtk_reads_back(path, name).astype(np.float64)
        )
        assert volumes[name].data[MARK] == MARK_VALUE
    magnitude = np.linalg.norm(vtk_reads_back(path, "velocity"), axis=-1)
    np.testing.assert_array_equal(volumes["velocity_magnitude"].data, magnitude.astype(np.float32))
    only(read_grid(path, field_name="rho"))


@pytest.mark.parametrize("mode", ["ascii", "binary"])
def test_vti_with_its_data_inline_past_the_header_checks_chunk_is_read(tmp_path, mode):
    # ParaView's "ascii" and inline base64 .vti hold their values as text between tags: a
    # file over the header check's 16 MiB scan chunk (here 160 x 160 x 144 float32, 20-40
    # MB of text) was refused as "a tag longer than 16 MiB". It reads as VTK reads it.
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

    from volviz.core import vtk_xml_header

    shape = (160, 160, 144)
    values = np.random.default_rng(3).random(int(np.prod(shape)), dtype=np.float32)
    image = vtkImageData()
    image.SetDimensions(*shape)
    array = numpy_to_vtk(values, deep=True)
    array.SetName("rho")
    image.GetPointData().AddArray(array)
    writer = vtkXMLImageDataWriter()
    path = tmp_path / "inline.vti"
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    writer.SetCompressorTypeToNone()
    writer.SetDataModeToAscii() if mode == "ascii" else writer.SetDataModeToBinary()
    assert writer.Write() == 1
    assert path.stat().st_size > vtk_xml_header.CHUNK
    volume = only(read_grid(path))
    np.testing.assert_array_equal(volume.data, vtk_reads_back_shape(path, "rho", shape))


def vtk_reads_back_shape(path, name, shape):
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader

    reader = vtkXMLImageDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return vtk_to_numpy(reader.GetOutput().GetPointData().GetArray(name)).reshape(shape, order="F")


def test_vti_origin_spacing_direction_and_extent_place_the_voxel(tmp_path):
    # Rotation by +90 degrees about z, anisotropic spacing, an offset origin and an extent not starting at 0.
    direction = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    image = vtk_image(
        {"rho": marked_grid("int16")},
        extent_min=(2, -1, 3),
        spacing=(0.5, 2.0, 3.0),
        origin=(10.0, 20.0, -30.0),
        direction=direction,
    )
    volume = only(read_grid(write_vti(tmp_path / "g.vti", image)))
    extent_index = np.asarray(MARK) + (2, -1, 3)
    expected = np.array([10.0, 20.0, -30.0]) + np.asarray(direction) @ (extent_index * (0.5, 2.0, 3.0))
    vtk_says = [0.0, 0.0, 0.0]
    image.TransformIndexToPhysicalPoint(*extent_index.tolist(), vtk_says)
    np.testing.assert_allclose(expected, vtk_says)
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], expected, rtol=0, atol=READER_WORLD_ABS)
    assert volume.data[MARK] == MARK_VALUE


def test_legacy_vtk_spacing_and_origin_place_the_voxel(tmp_path):
    image = vtk_image({"rho": marked_grid("int16")}, spacing=(0.5, 2.0, 3.0), origin=(10.0, 20.0, -30.0))
    volume = only(read_grid(write_legacy(tmp_path / "g.vtk", image)))
    expected = np.array([10.0, 20.0, -30.0]) + np.asarray(MARK) * (0.5, 2.0, 3.0)
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], expected, rtol=0, atol=READER_WORLD_ABS)


def test_legacy_vtk_unstructured_grid_is_refused_as_a_mesh(tmp_path):
    path = tmp_path / "mesh.vtk"
    path.write_text(
        "# vtk DataFile Version 3.0\nmesh\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n"
        "0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n"
    )
    with pytest.raises(VolVizError, match="is an unstructured grid; import it as a mesh") as err:
        read_grid(path)
    assert_names(err, path)


def test_vtk_truncated_files(tmp_path):
    image = vtk_image({"rho": marked_grid("float32")})
    for path in (write_vti(tmp_path / "t.vti", image), write_legacy(tmp_path / "t.vtk", image)):
        path.write_bytes(path.read_bytes()[: len(path.read_bytes()) * 2 // 3])
        with pytest.raises(VolVizError, match="cannot read") as err:
            read_grid(path)
        assert_names(err, path)


def test_legacy_vtk_fewer_values_than_dimensions(tmp_path):
    path = tmp_path / "short.vtk"
    path.write_text(
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 5 4 3\n"
        "SPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA 60\nSCALARS s float 1\nLOOKUP_TABLE default\n"
        + " ".join(["1"] * 59)
        + "\n"
    )
    with pytest.raises(VolVizError, match="mismatch of datasize") as err:
        read_grid(path)
    assert_names(err, path)


def test_legacy_vtk_header_claiming_a_trillion_voxels_fails_before_reading(tmp_path):
    path = tmp_path / "big.vtk"
    path.write_text(
        "# vtk DataFile Version 3.0\nx\nASCII\nDATASET STRUCTURED_POINTS\nDIMENSIONS 10000 10000 10000\n"
        "SPACING 1 1 1\nORIGIN 0 0 0\nPOINT_DATA 1000000000000\nSCALARS s float 1\nLOOKUP_TABLE default\n"
        "0 0 0\n"
    )
    with pytest.raises(VolVizError, match=r"1e\+12 voxels, more than the limit") as err:
        read_grid(path)
    assert_names(err, path)


def test_vti_cell_data_only_is_an_error_and_skipped_beside_point_data(tmp_path):
    cells = {"pressure": np.arange(4 * 3 * 2, dtype=np.float32)}
    path = write_vti(tmp_path / "cells.vti", vtk_image({}, cell_arrays=cells))
    with pytest.raises(VolVizError, match="holds cell data only \\(pressure\\)") as err:
        read_grid(path)
    assert_names(err, path)
    path = write_vti(tmp_path / "both.vti", vtk_image({"rho": marked_grid("int16")}, cell_arrays=cells))
    assert [v.field_name for v in read_grid(path)] == ["rho"]


def test_vti_nan_refused_or_masked(tmp_path):
    data = marked_grid("float64")
    data[1, 3, 0] = np.nan
    path = write_vti(tmp_path / "n.vti", vtk_image({"rho": data}))
    with pytest.raises(VolVizError, match=r"rho: value nan at voxel \(1, 3, 0\) is not finite") as err:
        read_grid(path)
    assert_names(err, path)
    volume = only(read_grid(path, nonfinite="mask"))
    assert volume.masked_voxels == 1 and volume.data[1, 3, 0] == 0


def test_vtk_missing_file_garbage_and_missing_package(tmp_path, monkeypatch):
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.vti")
    (tmp_path / "bad.vti").write_text("hello")
    with pytest.raises(VolVizError, match="not a VTK XML ImageData file"):
        read_grid(tmp_path / "bad.vti")
    (tmp_path / "bad.vtk").write_text("hello")
    with pytest.raises(VolVizError, match="cannot read legacy VTK header"):
        read_grid(tmp_path / "bad.vtk")
    monkeypatch.setitem(sys.modules, "vtkmodules.vtkIOXML", None)
    with pytest.raises(VolVizError, match=r"reading \.vti needs the vtk package \(pip install vtk\)"):
        read_grid(tmp_path / "bad.vti")


# ----------------------------------------------------------------------------------------------------- NIfTI


@pytest.mark.parametrize("dtype", ["uint8", "int16", "uint16", "float32", "float64"])
@pytest.mark.parametrize("name", ["brain.nii", "brain.nii.gz"])
def test_nifti_round_trip(tmp_path, dtype, name):
    import nibabel

    image = nibabel.Nifti1Image(marked_grid(dtype), np.eye(4))
    image.header.set_slope_inter(1.0, 0.0)
    nibabel.save(image, tmp_path / name)
    volume = only(read_grid(tmp_path / name))
    expected = np.asanyarray(nibabel.load(tmp_path / name).dataobj)
    assert volume.field_name == "brain"
    np.testing.assert_array_equal(volume.data.astype(np.float64), expected.astype(np.float64))
    assert volume.data[MARK] == MARK_VALUE


def test_nifti_scaling_makes_integers_floats(tmp_path):
    import nibabel

    image = nibabel.Nifti1Image(marked_grid("int16"), np.eye(4))
    image.header.set_slope_inter(0.5, -10.0)
    nibabel.save(image, tmp_path / "s.nii")
    volume = only(read_grid(tmp_path / "s.nii"))
    expected = np.asanyarray(nibabel.load(tmp_path / "s.nii").dataobj)
    np.testing.assert_array_equal(volume.data, expected.astype(np.float32))
    assert volume.data[MARK] == MARK_VALUE * 0.5 - 10.0 and volume.data[1, 0, 0] == -24.5


def test_nifti_affine_places_the_voxel(tmp_path):
    import nibabel

    # i steps -1.5 along y, j steps 0.5 along x, k steps 2 along z (a rotation with a flip), offset origin.
    affine = np.array([[0.0, 0.5, 0.0, -90.0], [-1.5, 0.0, 0.0, 120.0], [0.0, 0.0, 2.0, -60.0], [0, 0, 0, 1]])
    nibabel.save(nibabel.Nifti1Image(marked_grid("int16"), affine), tmp_path / "a.nii.gz")
    volume = only(read_grid(tmp_path / "a.nii.gz"))
    expected = nibabel.affines.apply_affine(affine, MARK)
    np.testing.assert_allclose(expected, [-89.5, 114.0, -56.0])
    # The header states no unit: millimetres, as NIfTI's readers take it, placed in metres.
    assert volume.length_unit == "mm"
    np.testing.assert_allclose(
        volume.index_to_world_points([MARK])[0], 1e-3 * expected, rtol=0, atol=1e-3 * READER_WORLD_ABS
    )


def test_nifti_4d_time_steps(tmp_path):
    import nibabel

    frames = np.stack([marked_grid("int16") + 1000 * t for t in range(3)], axis=-1)
    nibabel.save(nibabel.Nifti1Image(frames, np.eye(4)), tmp_path / "t.nii")
    first = only(read_grid(tmp_path / "t.nii"))
    assert (first.time_step, first.time_steps) == (0, 3)  # the file says there are more
    volume = only(read_grid(tmp_path / "t.nii", time_step=2))
    np.testing.assert_array_equal(volume.data, frames[..., 2])
    assert (volume.time_step, volume.time_steps) == (2, 3)
    assert volume.stats().as_dict()["time_steps"] == 3
    with pytest.raises(VolVizError, match="time step 3 is out of range: the file holds 3") as err:
        read_grid(tmp_path / "t.nii", time_step=3)
    assert_names(err, tmp_path / "t.nii")
    np.save(tmp_path / "g.npy", marked_grid("float32"))
    with pytest.raises(VolVizError, match="one time step") as err:
        read_grid(tmp_path / "g.npy", time_step=1)
    assert_names(err, tmp_path / "g.npy")


def test_nifti_truncated(tmp_path):
    import nibabel

    nibabel.save(nibabel.Nifti1Image(marked_grid("float32"), np.eye(4)), tmp_path / "t.nii")
    (tmp_path / "t.nii").write_bytes((tmp_path / "t.nii").read_bytes()[:-8])
    with pytest.raises(VolVizError, match="truncated: holds 232 bytes after its header's offset 352") as err:
        read_grid(tmp_path / "t.nii")
    assert_names(err, tmp_path / "t.nii")


@pytest.mark.parametrize("suffix", [".nii", ".nii.gz"])
@pytest.mark.parametrize("change", ["longer", "4D cut after its first step"])
def test_a_nifti_whose_data_is_not_the_length_its_header_says_is_refused(tmp_path, suffix, change):
    # nibabel reads the bytes one volume needs: 100 bytes more after the voxels, or a 4D
    # file cut inside its second step, read as if whole. Refused with both lengths, gzipped
    # too (its trailer's length, else inflating it in bounded reads).
    import gzip

    import nibabel

    shape = (*SHAPE, 2) if change.startswith("4D") else SHAPE
    nibabel.save(nibabel.Nifti1Image(np.ones(shape, np.float32), np.eye(4)), tmp_path / "a.nii")
    data = (tmp_path / "a.nii").read_bytes()
    assert read_grid(tmp_path / "a.nii")[0].data.shape == SHAPE
    data = data + bytes(100) if change == "longer" else data[:-40]
    path = tmp_path / f"b{suffix}"
    if suffix == ".nii.gz":
        with gzip.open(path, "wb") as stream:
            stream.write(data)
    else:
        path.write_bytes(data)
    expected = "longer than the 240 bytes" if change == "longer" else "fewer than the 480 bytes"
    with pytest.raises(VolVizError, match=expected) as err:
        read_grid(path)
    assert_names(err, path)


def test_a_multi_member_gzip_nifti_reads(tmp_path):
    # bgzip writes one gzip member per block: the last member's trailer gives its own length,
    # not the file's, so the check inflates the stream to count it, and it reads.
    import gzip

    import nibabel

    grid = marked_grid("float32")
    nibabel.save(nibabel.Nifti1Image(grid, np.eye(4)), tmp_path / "a.nii")
    data = (tmp_path / "a.nii").read_bytes()
    (tmp_path / "m.nii.gz").write_bytes(gzip.compress(data[:300]) + gzip.compress(data[300:]))
    np.testing.assert_array_equal(only(read_grid(tmp_path / "m.nii.gz")).data, grid)


def test_nifti_header_claiming_a_trillion_voxels_fails_before_reading(tmp_path):
    import nibabel

    header = nibabel.Nifti1Header()
    header.set_data_shape((10000, 10000, 10000))
    header.set_data_dtype(np.float32)
    with open(tmp_path / "big.nii", "wb") as out:
        header.write_to(out)
        out.write(bytes(16))
    with pytest.raises(VolVizError, match=r"1e\+12 voxels, more than the limit") as err:
        read_grid(tmp_path / "big.nii")
    assert_names(err, tmp_path / "big.nii")


def test_nifti_nan_refused_or_masked(tmp_path):
    import nibabel

    data = marked_grid("float32")
    data[2, 2, 2] = np.nan
    nibabel.save(nibabel.Nifti1Image(data, np.eye(4)), tmp_path / "n.nii")
    with pytest.raises(VolVizError, match=r"voxel \(2, 2, 2\) is not finite") as err:
        read_grid(tmp_path / "n.nii")
    assert_names(err, tmp_path / "n.nii")
    volume = only(read_grid(tmp_path / "n.nii", nonfinite="mask"))
    assert volume.masked_voxels == 1 and volume.data[2, 2, 2] == 0


def test_nifti_unsupported_and_unknown_dtype(tmp_path):
    import nibabel

    nibabel.save(nibabel.Nifti1Image(marked_grid("complex64"), np.eye(4)), tmp_path / "c.nii")
    with pytest.raises(VolVizError, match="unsupported dtype complex64") as err:
        read_grid(tmp_path / "c.nii")
    assert_names(err, tmp_path / "c.nii")
    nibabel.save(nibabel.Nifti1Image(marked_grid("int16"), np.eye(4)), tmp_path / "u.nii")
    raw = bytearray((tmp_path / "u.nii").read_bytes())
    raw[70:72] = struct.pack("<h", 1234)  # the header's datatype code
    (tmp_path / "u.nii").write_bytes(bytes(raw))
    with pytest.raises(VolVizError, match="unreadable NIfTI header .*1234") as err:
        read_grid(tmp_path / "u.nii")
    assert_names(err, tmp_path / "u.nii")


def test_nifti_not_3d_missing_and_garbage(tmp_path):
    import nibabel

    nibabel.save(nibabel.Nifti1Image(np.zeros((5, 4), np.float32), np.eye(4)), tmp_path / "flat.nii")
    with pytest.raises(
        VolVizError, match=r"expected a 3D \(or 4D\) image or a vector image .*got shape \(5, 4\)"
    ) as err:
        read_grid(tmp_path / "flat.nii")
    assert_names(err, tmp_path / "flat.nii")
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.nii.gz")
    (tmp_path / "bad.nii").write_text("hello")
    with pytest.raises(VolVizError, match="unreadable NIfTI header"):
        read_grid(tmp_path / "bad.nii")


# ------------------------------------------------------------------------------------------------------ TIFF


def as_pages(grid):
    """[x, y, z] grid to the (z, row, column) pages that show it upright: row 0 is the top, y = ny - 1."""
    return np.ascontiguousarray(grid[:, ::-1, :].transpose(2, 1, 0))


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "int16", "float32"])
@pytest.mark.parametrize("pages_one_by_one", [False, True])
def test_tiff_round_trip(tmp_path, dtype, pages_one_by_one):
    import tifffile

    grid = marked_grid(dtype)
    path = tmp_path / "stack.tif"
    if pages_one_by_one:
        with tifffile.TiffWriter(path) as tif:
            for page in as_pages(grid):
                tif.write(page, photometric="minisblack", metadata=None)
    else:
        tifffile.imwrite(path, as_pages(grid), photometric="minisblack")
    volume = only(read_grid(path))
    pages = tifffile.imread(path)
    assert pages.shape == (3, 4, 5) and volume.shape == SHAPE and volume.field_name == "stack"
    np.testing.assert_array_equal(
        volume.data.astype(np.float64), pages.transpose(2, 1, 0)[:, ::-1, :].astype(np.float64)
    )
    # The mark is in page 2, row 4 - 1 - 1 = 2 from the top, column 4.
    assert pages[2, 2, 4] == MARK_VALUE and volume.data[MARK] == MARK_VALUE


def test_tiff_top_row_is_the_top_of_the_volume(tmp_path):
    import tifffile

    pages = np.zeros((2, 4, 5), np.uint8)
    pages[:, 0, 0] = 7  # top-left pixel of every page
    tifffile.imwrite(tmp_path / "t.tif", pages, photometric="minisblack")
    volume = only(read_grid(tmp_path / "t.tif", voxel_size=(0.5, 0.25, 2.0), origin=(1.0, 2.0, 3.0)))
    assert volume.data[0, 3, 1] == 7 and volume.data.sum() == 14
    np.testing.assert_allclose(
        volume.index_to_world_points([(0, 3, 1)])[0], [1.0, 2.75, 5.0], rtol=0, atol=READER_WORLD_ABS
    )


@pytest.mark.parametrize("planarconfig", ["contig", "separate"])
def test_tiff_rgb_becomes_luminance(tmp_path, planarconfig):
    import tifffile

    rng = np.random.default_rng(3)
    pages = rng.integers(0, 256, size=(3, 4, 5, 3), dtype=np.uint8)
    if planarconfig == "separate":
        tifffile.imwrite(tmp_path / "rgb.tif", np.moveaxis(pages, -1, 1), photometric="rgb", planarconfig="separate")
    else:
        tifffile.imwrite(tmp_path / "rgb.tif", pages, photometric="rgb")
    volume = only(read_grid(tmp_path / "rgb.tif"))
    luminance = pages.astype(np.float64) @ [0.299, 0.587, 0.114]
    np.testing.assert_array_equal(volume.data, luminance.transpose(2, 1, 0)[:, ::-1, :].astype(np.float32))


def test_tiff_single_page_is_not_a_stack(tmp_path):
    import tifffile

    tifffile.imwrite(tmp_path / "one.tif", np.zeros((4, 5), np.uint8), photometric="minisblack")
    with pytest.raises(VolVizError, match="is a single 2D image") as err:
        read_grid(tmp_path / "one.tif")
    assert_names(err, tmp_path / "one.tif")


@pytest.mark.parametrize("keep", [200, -20])
def test_tiff_truncated(tmp_path, keep):
    import tifffile

    # Cut after the first page (the next page's offset points past the end), or in the last page's pixels.
    tifffile.imwrite(tmp_path / "t.tif", as_pages(marked_grid("uint16")), photometric="minisblack", metadata=None)
    (tmp_path / "t.tif").write_bytes((tmp_path / "t.tif").read_bytes()[:keep])
    with pytest.raises(VolVizError, match="truncated or damaged TIFF|truncated or unreadable pixel data") as err:
        read_grid(tmp_path / "t.tif")
    assert_names(err, tmp_path / "t.tif")


def test_tiff_nan_refused_or_masked(tmp_path):
    import tifffile

    grid = marked_grid("float32")
    grid[0, 0, 0] = np.nan
    tifffile.imwrite(tmp_path / "n.tif", as_pages(grid), photometric="minisblack")
    with pytest.raises(VolVizError, match=r"voxel \(0, 0, 0\) is not finite") as err:
        read_grid(tmp_path / "n.tif")
    assert_names(err, tmp_path / "n.tif")
    volume = only(read_grid(tmp_path / "n.tif", nonfinite="mask"))
    assert volume.masked_voxels == 1 and volume.data[MARK] == MARK_VALUE


def test_tiff_unsupported_dtype_missing_and_garbage(tmp_path):
    import tifffile

    tifffile.imwrite(tmp_path / "c.tif", as_pages(marked_grid("complex64")), photometric="minisblack")
    with pytest.raises(VolVizError, match="unsupported dtype complex64") as err:
        read_grid(tmp_path / "c.tif")
    assert_names(err, tmp_path / "c.tif")
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.tiff")
    (tmp_path / "bad.tif").write_text("hello")
    with pytest.raises(VolVizError, match="cannot read as TIFF"):
        read_grid(tmp_path / "bad.tif")


# ------------------------------------------------------------------------------------------------ PNG stacks


def write_png_stack(folder, pages, mode=None, name="slice_{}.png"):
    from PIL import Image

    folder.mkdir(exist_ok=True)
    for n, page in enumerate(pages):
        Image.fromarray(page, mode=mode).save(folder / name.format(n))
    return folder


@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
def test_png_stack_round_trip_in_numeric_order(tmp_path, dtype):
    from PIL import Image

    # 12 slices named slice_0.png .. slice_11.png: lexicographic order would put slice_10 before slice_2.
    shape = (5, 4, 12)
    grid = marked_grid(dtype, shape)
    folder = write_png_stack(tmp_path / "scan", as_pages(grid))
    (folder / "notes.txt").write_text("not a slice")
    (folder / "other_3.png").write_bytes(b"another set")
    for given in (folder / "slice_7.png", folder / "slice_0.png"):
        volume = only(read_grid(given))
        expected = np.stack([np.asarray(Image.open(folder / f"slice_{n}.png")) for n in range(12)])
        assert volume.shape == shape and volume.field_name == "slice"
        np.testing.assert_array_equal(
            volume.data.astype(np.float64), expected.transpose(2, 1, 0)[:, ::-1, :].astype(np.float64)
        )
        assert volume.data[MARK] == MARK_VALUE
    for n in (2, 10):
        assert volume.data[0, 3, n] == np.asarray(Image.open(folder / f"slice_{n}.png"))[0, 0]


def test_png_stack_from_a_folder(tmp_path):
    folder = write_png_stack(tmp_path / "ct", as_pages(marked_grid("uint8")), name="img{:03d}.png")
    volume = only(read_grid(folder, format_name="png_stack", voxel_size=(0.5, 0.5, 2.0)))
    assert volume.shape == SHAPE and volume.field_name == "img" and volume.data[MARK] == MARK_VALUE
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], [2.0, 0.5, 4.0], rtol=0, atol=READER_WORLD_ABS)


def test_png_stack_rgb_becomes_luminance(tmp_path):
    rng = np.random.default_rng(5)
    pages = rng.integers(0, 256, size=(3, 4, 5, 3), dtype=np.uint8)
    folder = write_png_stack(tmp_path / "rgb", pages)
    volume = only(read_grid(folder / "slice_0.png"))
    luminance = pages.astype(np.float64) @ [0.299, 0.587, 0.114]
    np.testing.assert_array_equal(volume.data, luminance.transpose(2, 1, 0)[:, ::-1, :].astype(np.float32))


def test_png_stack_slices_of_another_size_or_mode(tmp_path):
    from PIL import Image

    folder = write_png_stack(tmp_path / "s", as_pages(marked_grid("uint8")))
    Image.fromarray(np.zeros((4, 6), np.uint8)).save(folder / "slice_1.png")
    with pytest.raises(
        VolVizError, match="slice_1.png: is 6x4 pixels mode L, but the first slice slice_0.png is 5x4 mode L"
    ) as err:
        read_grid(folder / "slice_2.png")
    assert_names(err, folder / "slice_2.png")
    Image.fromarray(np.zeros((4, 5), np.uint16)).save(folder / "slice_1.png")
    with pytest.raises(VolVizError, match="slice_1.png: is 5x4 pixels mode I;16"):
        read_grid(folder / "slice_2.png")


def test_png_stack_numbering_gaps_and_duplicates(tmp_path):
    folder = write_png_stack(tmp_path / "s", as_pages(marked_grid("uint8", (5, 4, 4))))
    (folder / "slice_2.png").unlink()
    with pytest.raises(VolVizError, match="jump from 1 to 3 at slice_3.png") as err:
        read_grid(folder / "slice_0.png")
    assert_names(err, folder / "slice_0.png")
    (folder / "slice_01.png").write_bytes((folder / "slice_1.png").read_bytes())
    with pytest.raises(VolVizError, match="the same slice number 1"):
        read_grid(folder / "slice_0.png")


def test_png_stack_lone_image_unsupported_mode_and_missing(tmp_path):
    from PIL import Image

    Image.fromarray(np.zeros((4, 5), np.uint8)).save(tmp_path / "photo.png")
    with pytest.raises(VolVizError, match="is a single image, not a numbered slice stack") as err:
        read_grid(tmp_path / "photo.png")
    assert_names(err, tmp_path / "photo.png")
    folder = write_png_stack(tmp_path / "p", [np.zeros((4, 5), np.uint8)] * 2)
    Image.fromarray(np.zeros((4, 5), np.uint8)).convert("P").save(folder / "slice_1.png")
    with pytest.raises(VolVizError, match="slice_1.png: image mode P is not supported"):
        read_grid(folder / "slice_0.png")
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none_0.png")


def test_png_stack_truncated_slice(tmp_path):
    folder = write_png_stack(tmp_path / "t", as_pages(marked_grid("uint16")))
    data = (folder / "slice_1.png").read_bytes()
    (folder / "slice_1.png").write_bytes(data[: len(data) - 30])
    with pytest.raises(VolVizError, match="slice_1.png: truncated or unreadable pixels") as err:
        read_grid(folder / "slice_0.png")
    assert_names(err, folder / "slice_0.png")


def test_png_stack_of_huge_slices_fails_before_decoding(tmp_path):
    # 110 slices whose headers say 9000 x 9000 (under Pillow's own limit each): 8.9e9 voxels in all.
    folder = write_png_stack(tmp_path / "big", [np.zeros((2, 2), np.uint8)])
    png = bytearray((folder / "slice_0.png").read_bytes())
    png[16:24] = struct.pack(">II", 9000, 9000)  # IHDR width, height
    png[29:33] = struct.pack(">I", zlib.crc32(bytes(png[12:29])))  # IHDR checksum
    for n in range(110):
        (folder / f"slice_{n}.png").write_bytes(bytes(png))
    with pytest.raises(VolVizError, match=r"\(9000, 9000, 110\) is 8.91e\+09 voxels, more than the limit") as err:
        read_grid(folder / "slice_0.png")
    assert_names(err, folder / "slice_0.png")


# ----------------------------------------------------------------------------------------------------- DICOM


def write_dicom_series(
    folder,
    slices,
    *,
    orientation=(1, 0, 0, 0, 1, 0),
    spacing=(1.0, 1.0),
    modality="CT",
    slope=1.0,
    intercept=0.0,
    series_uid=None,
    names=None,
):
    """One single-frame file per (position, (rows, columns) int16 pixels), explicit VR little endian."""
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, generate_uid

    folder.mkdir(exist_ok=True)
    series_uid = series_uid or generate_uid()
    paths = []
    for n, (position, pixels) in enumerate(slices):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = CTImageStorage
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID, ds.SOPInstanceUID = CTImageStorage, meta.MediaStorageSOPInstanceUID
        ds.SeriesInstanceUID, ds.Modality = series_uid, modality
        ds.Rows, ds.Columns = pixels.shape
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        ds.PixelSpacing = list(spacing)
        ds.ImageOrientationPatient = list(orientation)
        if position is not None:
            ds.ImagePositionPatient = list(position)
        ds.RescaleSlope, ds.RescaleIntercept = slope, intercept
        ds.PixelData = np.ascontiguousarray(pixels, dtype="<i2").tobytes()
        paths.append(folder / (names[n] if names else f"IM{n:04d}.dcm"))
        ds.save_as(paths[-1], enforce_file_format=True)
    return paths


def dicom_slices(grid, positions):
    """(position, pixels[row, column]) per slice k of an [i, j, k] = [column, row, slice] grid."""
    return [(position, grid[:, :, k].T) for k, position in enumerate(positions)]


def test_dicom_round_trip_sorted_along_the_normal_in_hounsfield_units(tmp_path):
    import pydicom
    from pydicom.pixels import apply_rescale

    grid = marked_grid("int16")
    positions = [(0.0, 0.0, 2.5 * k) for k in range(3)]
    # File names in reverse slice order: the reader must sort by position, not by name.
    paths = write_dicom_series(
        tmp_path / "ct", dicom_slices(grid, positions), intercept=-1024.0, names=["c.dcm", "b.dcm", "a.dcm"]
    )
    volume = only(read_grid(paths[1]))
    by_position = [pydicom.dcmread(p) for p in paths]
    expected = np.stack([apply_rescale(ds.pixel_array, ds) for ds in by_position], axis=-1).transpose(1, 0, 2)
    assert volume.field_name == "HU" and volume.units == "HU" and volume.shape == SHAPE
    np.testing.assert_array_equal(volume.data.astype(np.float64), expected.astype(np.float64))
    assert volume.data[MARK] == MARK_VALUE - 1024.0
    assert only(read_grid(tmp_path / "ct", format_name="dicom")).data[MARK] == MARK_VALUE - 1024.0


def test_dicom_orientation_spacing_and_positions_place_the_voxel(tmp_path):
    # Rows run along (0.6, 0.8, 0), columns down -z, slices along the normal (-0.8, 0.6, 0), 2.5 mm apart.
    row_cosines, column_cosines = np.array([0.6, 0.8, 0.0]), np.array([0.0, 0.0, -1.0])
    normal = np.cross(row_cosines, column_cosines)
    first = np.array([-100.0, 50.0, 20.0])
    positions = [first + 2.5 * k * normal for k in range(3)]
    write_dicom_series(
        tmp_path / "mr",
        dicom_slices(marked_grid("int16"), positions),
        modality="MR",
        orientation=(*row_cosines, *column_cosines),
        spacing=(0.8, 0.5),
    )
    volume = only(read_grid(tmp_path / "mr" / "IM0000.dcm", scale=1.0))  # in the file's millimetres
    i, j, k = MARK
    # PixelSpacing = [between rows, between columns]: a column step i is 0.5 mm, a row step j 0.8 mm.
    lps = first + i * 0.5 * row_cosines + j * 0.8 * column_cosines + k * 2.5 * normal
    np.testing.assert_allclose(volume.index_to_world_points([MARK])[0], lps_to_ras(lps), rtol=0, atol=READER_WORLD_ABS)
    assert volume.data[MARK] == MARK_VALUE and volume.field_name == "IM0000" and volume.units == ""
    # By default DICOM's millimetres are placed in metres, and the volume says so.
    metres = only(read_grid(tmp_path / "mr" / "IM0000.dcm"))
    assert (metres.length_unit, metres.world_scale) == ("mm", 1e-3)
    np.testing.assert_allclose(
        metres.index_to_world_points([MARK])[0], 1e-3 * lps_to_ras(lps), rtol=0, atol=1e-3 * READER_WORLD_ABS
    )


def test_dicom_uneven_slice_spacing_names_the_slice(tmp_path):
    positions = [(0.0, 0.0, z) for z in (0.0, 2.0, 4.0, 7.0)]
    write_dicom_series(tmp_path / "s", dicom_slices(marked_grid("int16", (5, 4, 4)), positions))
    with pytest.raises(
        VolVizError, match="IM0003.dcm: is 3 mm from the previous slice IM0002.dcm, but the median step is 2 mm"
    ) as err:
        read_grid(tmp_path / "s", format_name="dicom")
    assert_names(err, tmp_path / "s")


def test_dicom_missing_position_mixed_sizes_and_duplicates(tmp_path):
    slices = dicom_slices(marked_grid("int16"), [(0, 0, 0), None, (0, 0, 2)])
    write_dicom_series(tmp_path / "a", slices)
    with pytest.raises(VolVizError, match="IM0001.dcm: has no ImagePositionPatient") as err:
        read_grid(tmp_path / "a", format_name="dicom")
    assert_names(err, tmp_path / "a")
    slices = dicom_slices(marked_grid("int16"), [(0, 0, 0), (0, 0, 1), (0, 0, 2)])
    slices[2] = ((0, 0, 2), np.zeros((4, 6), np.int16))
    write_dicom_series(tmp_path / "b", slices)
    with pytest.raises(VolVizError, match="IM0002.dcm: is 6x4 pixels, but IM0000.dcm is 5x4"):
        read_grid(tmp_path / "b", format_name="dicom")
    write_dicom_series(tmp_path / "c", dicom_slices(marked_grid("int16"), [(0, 0, 0), (0, 0, 1), (0, 0, 1)]))
    with pytest.raises(VolVizError, match="IM0002.dcm: lies at the same position as IM0001.dcm"):
        read_grid(tmp_path / "c", format_name="dicom")


def test_dicom_single_slice_steps_by_its_thickness(tmp_path):
    import pydicom

    (path,) = write_dicom_series(tmp_path / "one", [((1.0, 2.0, 3.0), np.arange(20, dtype=np.int16).reshape(4, 5))])
    ds = pydicom.dcmread(path)
    ds.SliceThickness = 1.5
    ds.save_as(path)
    volume = only(read_grid(path, scale=1.0))  # in the file's millimetres
    assert volume.shape == (5, 4, 1) and volume.data[4, 3, 0] == 19
    np.testing.assert_allclose(volume.index_to_world[:3, 2], [0.0, 0.0, 1.5], rtol=0, atol=READER_WORLD_ABS)
    np.testing.assert_allclose(volume.index_to_world[:3, 3], [-1.0, -2.0, 3.0], rtol=0, atol=READER_WORLD_ABS)


def test_dicom_folder_with_two_series_and_a_stray_file(tmp_path):
    grid = marked_grid("int16")
    first = write_dicom_series(tmp_path / "d", dicom_slices(grid, [(0, 0, k) for k in range(3)]))
    write_dicom_series(
        tmp_path / "d",
        dicom_slices(grid, [(0, 0, k) for k in range(3)]),
        modality="MR",
        names=["MR0.dcm", "MR1.dcm", "MR2.dcm"],
    )
    (tmp_path / "d" / "README.txt").write_text("not DICOM")
    with pytest.raises(VolVizError, match="holds 2 DICOM series") as err:
        read_grid(tmp_path / "d", format_name="dicom")
    assert_names(err, tmp_path / "d")
    # The error and dicom_series_in list each series: UID, modality, slice count; series_uid picks one.
    from volviz.core.readers.dicom_series import dicom_series_in

    listed = dicom_series_in(tmp_path / "d")
    assert sorted((s.modality, s.slices) for s in listed) == [("CT", 3), ("MR", 3)]
    for summary in listed:
        assert summary.uid in str(err.value) and "--series-uid" in str(err.value)
    mr = next(s.uid for s in listed if s.modality == "MR")
    assert only(read_grid(tmp_path / "d", series_uid=mr)).shape == only(read_grid(tmp_path / "d" / "MR1.dcm")).shape
    assert only(read_grid(tmp_path / "d", series_uid=mr)).field_name != "HU"
    assert only(read_grid(first[0])).field_name == "HU"
    assert only(read_grid(tmp_path / "d" / "MR1.dcm")).field_name == "MR1"


def test_dicom_header_claiming_a_trillion_voxels_fails_before_reading_pixels(tmp_path):
    # 65535 x 65535 pixels per slice (the largest Rows/Columns can say), 3 slices, no real pixels.
    tiny = np.zeros((1, 1), np.int16)
    paths = write_dicom_series(tmp_path / "big", [((0, 0, k), tiny) for k in range(3)])
    import pydicom

    for path in paths:
        ds = pydicom.dcmread(path)
        ds.Rows = ds.Columns = 65535
        ds.save_as(path)
    with pytest.raises(VolVizError, match=r"\(65535, 65535, 3\) is 1.29e\+10 voxels, more than the limit") as err:
        read_grid(paths[0])
    assert_names(err, paths[0])


def test_dicom_truncated_pixel_data_missing_file_and_not_dicom(tmp_path):
    import pydicom

    paths = write_dicom_series(tmp_path / "t", dicom_slices(marked_grid("int16"), [(0, 0, k) for k in range(3)]))
    ds = pydicom.dcmread(paths[1])
    ds.PixelData = ds.PixelData[:-6]
    ds.save_as(paths[1])
    with pytest.raises(
        VolVizError, match="IM0001.dcm: the pixel data holds 34 bytes, its header needs 40 .*cut short"
    ) as err:
        read_grid(paths[0])
    assert_names(err, paths[0])
    with pytest.raises(VolVizError, match="file not found"):
        read_grid(tmp_path / "none.dcm")
    (tmp_path / "fake.dcm").write_text("hello")
    with pytest.raises(VolVizError, match="fake.dcm: not a DICOM file"):
        read_grid(tmp_path / "fake.dcm")


# ------------------------------------------------------------------------------------------------- registry


@pytest.mark.parametrize(
    "name, fmt",
    [
        ("a.nrrd", "nrrd"),
        ("a.nhdr", "nrrd"),
        ("a.raw", "raw"),
        ("a.bin", "raw"),
        ("a.vti", "vti"),
        ("a.vtk", "vtk_image"),
        ("a.nii", "nifti"),
        ("a.NII.GZ", "nifti"),
        ("a.tif", "tiff"),
        ("a.tiff", "tiff"),
        ("s_001.png", "png_stack"),
        ("a.dcm", "dicom"),
    ],
)
def test_formats_are_found_by_extension(name, fmt):
    assert format_for(name).name == fmt


def _marked_hyperstack():
    """(T, Z, C, Y, X) = (3, 5, 2, 16, 20) zeros with one voxel marked per (t, c): value
    10 t + c + 1 at z 3, row 5, column 7."""
    stack = np.zeros((3, 5, 2, 16, 20), np.float32)
    for t in range(3):
        for c in range(2):
            stack[t, 3, c, 5, 7] = 10 * t + c + 1
    return stack


def _marked_voxel_world(volume):
    (index,) = np.argwhere(volume.data > 0)
    return volume.index_to_world_points([index])[0], volume.data[tuple(index)]


def test_imagej_hyperstack_channels_time_and_micrometre_spacing(tmp_path):
    import tifffile

    path = tmp_path / "cells.tif"
    tifffile.imwrite(
        path,
        _marked_hyperstack(),
        imagej=True,
        resolution=(1 / 0.25, 1 / 0.5),
        metadata={"spacing": 2.0, "unit": "micron", "axes": "TZCYX"},
    )
    first = read_grid(path)
    assert [v.field_name for v in first] == ["cells_c0", "cells_c1"]
    assert all((v.time_step, v.time_steps) == (0, 3) for v in first)
    volumes = read_grid(path, time_step=2)
    for c, volume in enumerate(volumes):
        assert volume.shape == (20, 16, 5) and (volume.length_unit, volume.world_scale) == ("micron", 1e-6)
        np.testing.assert_allclose(volume.voxel_size, (0.25e-6, 0.5e-6, 2e-6), rtol=FLOAT64_ROUNDING_REL)
        where, value = _marked_voxel_world(volume)
        assert value == 20 + c + 1  # the step and channel asked for
        # column 7 -> i = 7; row 5 -> j = 15 - 5 (rows count down from the top); page 3 -> k = 3
        np.testing.assert_allclose(where, (7 * 0.25e-6, 10 * 0.5e-6, 3 * 2e-6), rtol=FLOAT64_ROUNDING_REL)
    with pytest.raises(VolVizError, match="time step 3 is out of range: the file holds 3") as err:
        read_grid(path, time_step=3)
    assert_names(err, path)


def test_ome_tiff_channel_names_and_physical_sizes(tmp_path):
    import tifffile

    path = tmp_path / "tissue.ome.tif"
    tifffile.imwrite(
        path,
        _marked_hyperstack()[1],
        metadata={
            "axes": "ZCYX",
            "PhysicalSizeX": 0.25,
            "PhysicalSizeY": 0.5,
            "PhysicalSizeZ": 2.0,
            "PhysicalSizeXUnit": "µm",
            "Channel": {"Name": ["DAPI", "GFP"]},
        },
    )
    volumes = read_grid(path)
    assert [v.field_name for v in volumes] == ["tissue_DAPI", "tissue_GFP"]
    for c, volume in enumerate(volumes):
        assert (volume.time_steps, volume.length_unit) == (1, "µm")
        where, value = _marked_voxel_world(volume)
        assert value == 10 + c + 1
        np.testing.assert_allclose(where, (7 * 0.25e-6, 10 * 0.5e-6, 3 * 2e-6), rtol=FLOAT64_ROUNDING_REL)
    # The user's voxel size wins over the file's, in metres.
    (given,) = read_grid(path, voxel_size=0.001, field_name=None)[:1]
    np.testing.assert_allclose(given.voxel_size, (0.001,) * 3)


def _write_mrc(path, data, voxel=(1.5, 2.0, 2.5), start=(2, 3, 4), origin=(10.0, 20.0, 30.0), axes=(1, 2, 3)):
    import mrcfile

    with mrcfile.new(path, overwrite=True) as mrc:
        mrc.set_data(data)
        mrc.voxel_size = voxel
        mrc.header.nxstart, mrc.header.nystart, mrc.header.nzstart = start
        mrc.header.origin = origin
        mrc.header.mapc, mrc.header.mapr, mrc.header.maps = axes


def test_mrc_map_places_a_marked_voxel_in_angstroms(tmp_path):
    """A map written with mrcfile (sections, rows, columns): the marked voxel at column 7,
    row 5, section 3 lands at ORIGIN + (start + index) * voxel, angstroms in metres; with
    MAPC/MAPR/MAPS permuted, the axes follow."""
    data = np.zeros((6, 8, 10), np.float32)  # (sections z, rows y, columns x)
    data[3, 5, 7] = 4.0
    _write_mrc(tmp_path / "map.mrc", data)
    volume = only(read_grid(tmp_path / "map.mrc"))
    assert volume.shape == (10, 8, 6) and (volume.length_unit, volume.world_scale) == ("angstrom", 1e-10)
    (index,) = np.argwhere(volume.data > 0)
    assert tuple(index) == (7, 5, 3)
    expected = np.array([10 + (2 + 7) * 1.5, 20 + (3 + 5) * 2.0, 30 + (4 + 3) * 2.5]) * 1e-10
    np.testing.assert_allclose(volume.index_to_world_points([index])[0], expected, rtol=FLOAT32_ROUNDING_REL)
    # Columns along z, rows along x, sections along y.
    _write_mrc(
        tmp_path / "permuted.map", data, voxel=(1.0, 1.0, 1.0), start=(0, 0, 0), origin=(0, 0, 0), axes=(3, 1, 2)
    )
    permuted = only(read_grid(tmp_path / "permuted.map"))
    assert permuted.shape == (8, 6, 10)  # x = rows, y = sections, z = columns
    (index,) = np.argwhere(permuted.data > 0)
    assert tuple(index) == (5, 3, 7)


def test_a_broken_mrc_map_is_refused_naming_the_file(tmp_path):
    data = np.ones((6, 8, 10), np.float32)
    _write_mrc(tmp_path / "map.mrc", data)
    whole = (tmp_path / "map.mrc").read_bytes()
    (tmp_path / "short.mrc").write_bytes(whole[: len(whole) - 100])
    with pytest.raises(VolVizError, match="truncated or unreadable|not a readable") as err:
        read_grid(tmp_path / "short.mrc")
    assert_names(err, tmp_path / "short.mrc")
    (tmp_path / "junk.mrc").write_bytes(b"not a map" * 200)
    with pytest.raises(VolVizError, match="not a readable MRC") as err:
        read_grid(tmp_path / "junk.mrc")
    assert_names(err, tmp_path / "junk.mrc")


def test_an_option_the_format_would_ignore_is_refused(tmp_path):
    np.save(tmp_path / "g.npy", marked_grid("float32"))
    with pytest.raises(VolVizError, match="take no --series-uid") as err:
        read_grid(tmp_path / "g.npy", series_uid="1.2.3")
    assert_names(err, tmp_path / "g.npy")
    with pytest.raises(VolVizError, match="take no --shape, --dtype"):
        read_grid(tmp_path / "g.npy", shape=(4, 4, 4), dtype="uint8")


def _refused_without_hanging(call, timeout=20.0):
    """Run ``call`` in a thread: it must end (a read from a FIFO would block for ever) and
    raise VolVizError; returns the error."""
    import threading

    outcome = {}

    def run():
        try:
            call()
        except Exception as err:  # noqa: BLE001 (the outcome is checked below)
            outcome["error"] = err

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(timeout)
    assert not worker.is_alive(), "the read hung"
    assert isinstance(outcome.get("error"), VolVizError), outcome
    return outcome["error"]


def test_special_files_are_refused_before_they_are_opened(tmp_path):
    import os

    os.mkfifo(tmp_path / "pipe.npy")
    err = _refused_without_hanging(lambda: read_grid(tmp_path / "pipe.npy"))
    assert "named pipe" in str(err) and str(tmp_path / "pipe.npy") in str(err)
    err = _refused_without_hanging(lambda: read_grid("/dev/zero", format_name="npy"))
    assert "a device" in str(err)


@pytest.mark.parametrize(
    "data_file, reason",
    [("pipe.raw", "named pipe"), ("../outside.raw", "outside the folder of"), ("/etc/passwd", "outside")],
)
def test_a_detached_nrrd_reads_only_a_regular_file_beside_it(tmp_path, data_file, reason):
    import os

    folder = tmp_path / "scan"
    folder.mkdir()
    os.mkfifo(folder / "pipe.raw")
    (tmp_path / "outside.raw").write_bytes(bytes(64))
    (folder / "h.nhdr").write_text(
        f"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4 4\nencoding: raw\ndata file: {data_file}\n"
    )
    err = _refused_without_hanging(lambda: read_grid(folder / "h.nhdr"))
    assert reason in str(err) and "data file" in str(err)


def test_a_damaged_npz_member_and_an_empty_npy_are_errors_naming_the_file(tmp_path):
    np.savez(tmp_path / "a.npz", x=np.arange(64, dtype=np.float32).reshape(4, 4, 4))
    damaged = bytearray((tmp_path / "a.npz").read_bytes())
    damaged[100] ^= 0xFF  # inside the member's data: its CRC-32 no longer matches
    (tmp_path / "crc.npz").write_bytes(bytes(damaged))
    with pytest.raises(VolVizError, match="damaged archive member") as err:
        read_grid(tmp_path / "crc.npz")
    assert_names(err, tmp_path / "crc.npz")
    (tmp_path / "empty.npy").write_bytes(b"")
    with pytest.raises(VolVizError, match="cannot read as .npy") as err:
        read_grid(tmp_path / "empty.npy")
    assert_names(err, tmp_path / "empty.npy")


def test_a_gzip_nrrd_whose_stream_outgrows_its_sizes_is_refused_as_it_decompresses(tmp_path):
    # 8^3 float32 voxels (2 KB) claimed, 256 MB of zeros in the stream (250 KB compressed):
    # pynrrd decompressed it all before finding out; the read stops past the 2 KB.
    import gzip
    import tracemalloc

    path = write_nrrd_text(tmp_path / "bomb.nrrd", b"", type="float", sizes="8 8 8")
    head = path.read_bytes().replace(b"encoding: raw", b"encoding: gzip")
    zeros = gzip.compress(bytes(1 << 24), compresslevel=9)
    path.write_bytes(head + b"".join([zeros] * 16))  # gzip members one after another: 256 MB
    tracemalloc.start()
    with pytest.raises(VolVizError, match=r"bomb\.nrrd.*decompresses to more than the 2048 bytes"):
        read_grid(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 8 << 20
