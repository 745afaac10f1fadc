"""VTK XML files whose header disagrees with the data they hold, checked in Python
before VTK or meshio read them (core/vtk_xml_header.py): a .vtp claiming 2e9 points made VTK
abort the process (it allocates what NumberOfPoints says); a .vti with 500 values for 120
points read the first 120; a NaN or infinite Spacing or Origin read as 1 and 0; a .vtu
whose cell data holds more values than cells, or whose tetrahedra have 3 nodes, read as
something else (meshio splits and indexes by the cell types, not by the data). Every file
is written by VTK or meshio, then edited by hand."""

import re
from pathlib import Path

import fuzz_inputs
import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.fe_files import read_fe_mesh
from volviz.core.readers import read_grid

vtk = pytest.importorskip("vtk")
from vtk.util import numpy_support  # noqa: E402

SHAPE = (6, 5, 4)


def _image(path: Path, mode: str = "appended") -> bytes:
    image = vtk.vtkImageData()
    image.SetDimensions(*SHAPE)
    image.SetSpacing(0.5, 0.5, 0.5)
    array = numpy_support.numpy_to_vtk(np.arange(120, dtype=np.float32) + 1.0, deep=True)
    array.SetName("density")
    image.GetPointData().SetScalars(array)
    writer = vtk.vtkXMLImageDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(image)
    if mode == "ascii":
        writer.SetDataModeToAscii()
    elif mode == "binary":
        writer.SetDataModeToBinary()
    elif mode == "raw":
        writer.SetDataModeToAppended()
        writer.EncodeAppendedDataOff()
    if mode in ("ascii", "uncompressed"):
        writer.SetCompressorTypeToNone()
    writer.Write()
    return path.read_bytes()


def _points(path: Path, mode: str = "appended") -> bytes:
    rng = np.random.default_rng(3)
    points = vtk.vtkPoints()
    points.SetData(numpy_support.numpy_to_vtk(rng.random((50, 3)), deep=True))
    poly = vtk.vtkPolyData()
    poly.SetPoints(points)
    mass = numpy_support.numpy_to_vtk(np.full(50, 0.02), deep=True)
    mass.SetName("mass")
    poly.GetPointData().AddArray(mass)
    writer = vtk.vtkXMLPolyDataWriter()
    writer.SetFileName(str(path))
    writer.SetInputData(poly)
    if mode == "raw":
        writer.EncodeAppendedDataOff()
    elif mode == "binary":
        writer.SetDataModeToBinary()
    elif mode == "ascii":
        writer.SetDataModeToAscii()
    writer.Write()
    return path.read_bytes()


def _in_child(path: Path, kind: str) -> dict:
    worker = fuzz_inputs.Worker()
    try:
        return worker.run(fuzz_inputs.Case(path.suffix, kind, "by hand", str(path)), timeout=60.0)
    finally:
        worker.stop()


@pytest.mark.parametrize("mode", ["appended", "raw", "binary", "ascii"])
def test_a_vtp_claiming_two_billion_points_is_refused_before_vtk_allocates_them(tmp_path, mode):
    data = _points(tmp_path / "p.vtp", mode)
    (tmp_path / "big.vtp").write_bytes(re.sub(rb'NumberOfPoints="\d+"', b'NumberOfPoints="2000000000"', data, count=1))
    result = _in_child(tmp_path / "big.vtp", "particles")
    assert result["outcome"] == "refused", result
    assert "big.vtp" in result["detail"] and "2000000000" in result["detail"], result
    assert result["detail"].count("Points") >= 1, result


@pytest.mark.parametrize("mode", ["ascii", "binary", "raw", "appended", "uncompressed"])
def test_a_vti_array_with_more_values_than_points_is_refused(tmp_path, mode):
    _image(tmp_path / "a.vti", mode)
    assert read_grid(tmp_path / "a.vti")[0].data.max() == 120.0  # the file as VTK wrote it reads
    # 500 values for the 120 points: the array written again, longer, in the same mode.
    longer = tmp_path / "long"
    longer.mkdir()
    image = vtk.vtkImageData()
    image.SetDimensions(10, 10, 5)
    values = numpy_support.numpy_to_vtk(np.arange(500, dtype=np.float32) + 1.0, deep=True)
    values.SetName("density")
    image.GetPointData().SetScalars(values)
    writer = vtk.vtkXMLImageDataWriter()
    writer.SetFileName(str(longer / "a.vti"))
    writer.SetInputData(image)
    {"ascii": writer.SetDataModeToAscii, "binary": writer.SetDataModeToBinary}.get(mode, lambda: None)()
    if mode == "raw":
        writer.EncodeAppendedDataOff()
    if mode in ("ascii", "uncompressed"):
        writer.SetCompressorTypeToNone()
    writer.Write()
    text = (longer / "a.vti").read_bytes()
    for extent in (b'WholeExtent="0 9 0 9 0 4"', b'Extent="0 9 0 9 0 4"'):
        text = text.replace(extent, extent.replace(b"0 9 0 9 0 4", b"0 5 0 4 0 3"))
    (tmp_path / "lie.vti").write_bytes(text)
    with pytest.raises(VolVizError, match=r"500 values.* 120 points") as err:
        read_grid(tmp_path / "lie.vti")
    assert "lie.vti" in str(err.value) and "density" in str(err.value)


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
@pytest.mark.parametrize("attribute", ["Spacing", "Origin"])
def test_a_vti_spacing_or_origin_that_is_not_finite_is_refused(tmp_path, attribute, value):
    data = _image(tmp_path / "a.vti")
    poked = re.sub(rf'{attribute}="[^"]*"'.encode(), f'{attribute}="{value} 0.5 0.5"'.encode(), data, count=1)
    (tmp_path / "bad.vti").write_bytes(poked)
    with pytest.raises(VolVizError, match=rf"{attribute}.*{value}") as err:
        read_grid(tmp_path / "bad.vti")
    assert "bad.vti" in str(err.value) and "np." not in str(err.value)


@pytest.mark.parametrize("value", ["nan", "inf"])
@pytest.mark.parametrize("keyword", ["SPACING", "ORIGIN"])
def test_a_legacy_vtk_spacing_or_origin_that_is_not_finite_is_refused_naming_it(tmp_path, keyword, value):
    image = vtk.vtkImageData()
    image.SetDimensions(*SHAPE)
    array = numpy_support.numpy_to_vtk(np.arange(120, dtype=np.float32) + 1.0, deep=True)
    array.SetName("density")
    image.GetPointData().SetScalars(array)
    writer = vtk.vtkStructuredPointsWriter()
    writer.SetFileName(str(tmp_path / "a.vtk"))
    writer.SetInputData(image)
    writer.SetFileTypeToBinary()
    writer.Write()
    data = (tmp_path / "a.vtk").read_bytes()
    (tmp_path / "bad.vtk").write_bytes(
        re.sub(rb"%s [^\n]*" % keyword.encode(), f"{keyword} {value} 1 1".encode(), data)
    )
    with pytest.raises(VolVizError, match=rf"{keyword}.*{value}") as err:
        read_grid(tmp_path / "bad.vtk")
    assert "bad.vtk" in str(err.value)


def _mesh(path: Path, binary: bool) -> bytes:
    import meshio

    points = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
    tetra = [("tetra", np.array([[0, 1, 2, 3], [1, 2, 3, 4]]))]
    meshio.Mesh(points, tetra, cell_data={"p": [np.array([1.0, 2.0])]}).write(path, binary=binary)
    return path.read_bytes()


def test_vtu_cell_data_longer_than_the_cells_is_refused(tmp_path):
    # meshio splits a piece's cell data by its blocks' sizes and drops the rest.
    text = _mesh(tmp_path / "m.vtu", binary=False).decode()
    assert read_fe_mesh(tmp_path / "m.vtu").cell_count == 2
    longer = re.sub(r'(Name="p" format="ascii">\s*\S+\s+\S+)', r"\1 3.0 4.0", text)
    (tmp_path / "long.vtu").write_text(longer)
    with pytest.raises(VolVizError, match=r"4 values.* 2 cells") as err:
        read_fe_mesh(tmp_path / "long.vtu")
    assert "long.vtu" in str(err.value) and "'p'" in str(err.value)


def test_vtu_tetrahedra_of_three_nodes_are_refused(tmp_path):
    # The offsets say 3 nodes a cell, the types say tetra: meshio indexed 4 nodes back from
    # each offset (the first cell took the connectivity's last node) and read two tetrahedra.
    text = _mesh(tmp_path / "m.vtu", binary=False).decode()
    text = re.sub(r'(Name="connectivity" format="ascii">)\s*0\s+1\s+2\s+3\s+1\s+2\s+3\s+4', r"\1 0 1 2 1 2 3", text)
    text = re.sub(r'(Name="offsets" format="ascii">)\s*4\s+8', r"\1 3 6", text)
    (tmp_path / "three.vtu").write_text(text)
    with pytest.raises(VolVizError, match=r"cell 0 .*3 nodes.*tetra.* 4") as err:
        read_fe_mesh(tmp_path / "three.vtu")
    assert "three.vtu" in str(err.value)


def test_vtu_cell_arrays_that_do_not_decode_are_refused(tmp_path):
    # Found by the fuzz harness: offsets that are not numbers (or a damaged compressed block)
    # came out of the cells check as a ValueError or zlib.error, not a refusal.
    text = _mesh(tmp_path / "m.vtu", binary=False).decode()
    (tmp_path / "bad.vtu").write_text(re.sub(r'(Name="offsets" format="ascii">)\s*4\s+8', r"\1 4 |8", text))
    with pytest.raises(VolVizError, match=r"bad\.vtu.*'offsets'.*cannot read its values"):
        read_fe_mesh(tmp_path / "bad.vtu")
    binary = _mesh(tmp_path / "b.vtu", binary=True)
    at = binary.find(b'Name="offsets"')
    start = binary.find(b">", at) + 1
    chunk = binary[start : binary.find(b"<", start)]
    damaged = chunk.strip()[:32] + (b"A" if chunk.strip()[32:33] != b"A" else b"B") + chunk.strip()[33:]
    (tmp_path / "bad.vtu").write_bytes(binary[:start] + damaged + binary[start + len(chunk) :])
    with pytest.raises(VolVizError, match=r"bad\.vtu.*'offsets'"):
        read_fe_mesh(tmp_path / "bad.vtu")
