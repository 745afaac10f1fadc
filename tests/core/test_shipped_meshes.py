"""Mesh files other libraries ship, read by VolViz's FE reader against VTK's own reader of
the same file (an independent oracle): PyVista's hexahedral beam, a legacy VTK 4.1 file that
names its arrays' types as VTK 9 writes them (vtktypeint64), which meshio's 4.2 reader refuses
by itself."""

from pathlib import Path

import numpy as np
import pytest

from volviz.core.fe_files import read_fe_mesh

pytest.importorskip("pyvista")
vtk = pytest.importorskip("vtk")


def _hexbeam() -> Path:
    import pyvista

    return Path(pyvista.__file__).parent / "examples" / "hexbeam.vtk"


def test_pyvistas_hexbeam_reads_as_vtk_reads_it():
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkUnstructuredGridReader()
    reader.SetFileName(str(_hexbeam()))
    reader.ReadAllScalarsOn()
    reader.Update()
    grid = reader.GetOutput()
    mesh = read_fe_mesh(_hexbeam())
    np.testing.assert_array_equal(mesh.points, vtk_to_numpy(grid.GetPoints().GetData()))
    assert sum(len(c) for c in mesh.cells.values()) == grid.GetNumberOfCells() == 40
    expected = vtk_to_numpy(grid.GetPointData().GetArray("sample_point_scalars"))
    np.testing.assert_array_equal(mesh.point_data["sample_point_scalars"], expected)
