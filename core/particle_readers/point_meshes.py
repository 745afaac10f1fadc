"""Particles stored as mesh points: VTK (.vtu, legacy .vtk) and PLY through
meshio, VTK XML PolyData (.vtp, as DualSPHysics and SPlisHSPlasH write it)
through vtk, which the extension does not bundle (it is in the dev
environment; a clear error otherwise). Point data become fields."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import VolVizError
from ..memory_budget import check_fits
from ..vtk_xml_header import check_vtk_xml_header
from .columns import particles_from_arrays
from .ply_header import check_ply_file


def _arrays_of(points, point_data) -> dict:
    arrays = {"position": np.asarray(points, dtype=np.float64)[:, :3] if np.ndim(points) == 2 else points}
    for name, values in point_data.items():
        arrays[name] = np.asarray(values)
    return arrays


def read_meshio_points(path, *, columns=None, notes=None, **_):
    import meshio

    if Path(path).suffix.lower() == ".vtu":
        check_vtk_xml_header(path, "UnstructuredGrid")  # what meshio would split or index wrongly
    elif Path(path).suffix.lower() == ".ply":
        check_ply_file(path)  # what meshio would loop on, or read on into the next element
    try:
        mesh = meshio.read(path)
    # meshio raises ReadError, ValueError, KeyError... for bad files, and exits on some.
    except (Exception, SystemExit) as err:
        raise VolVizError(f"not a readable point file ({type(err).__name__}: {err})", path=path) from None
    if len(mesh.points) == 0:
        raise VolVizError("the file holds no particles", path=path, element="points")
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    return particles_from_arrays(_arrays_of(points, mesh.point_data), path=path, mapping=columns, notes=notes)


def read_vtp(path, *, columns=None, notes=None, **_):
    try:
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader
    except ImportError:
        raise VolVizError(
            "reading .vtp needs the vtk Python package (pip install vtk), which VolViz does not bundle", path=path
        ) from None
    declared = check_vtk_xml_header(path, "PolyData")  # what VTK would crash on, or read as other data
    # VTK holds every array at once, and the positions and fields are copied once more here.
    check_fits(2 * declared.declared_bytes, "reading its arrays", path=path, element="arrays")
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    data = reader.GetOutput()
    if reader.GetErrorCode() or data is None or data.GetPoints() is None or data.GetNumberOfPoints() == 0:
        raise VolVizError("not a readable VTK PolyData file, or it holds no points", path=path)
    points = vtk_to_numpy(data.GetPoints().GetData()).astype(np.float64)
    point_data = {}
    pd = data.GetPointData()
    for i in range(pd.GetNumberOfArrays()):
        array = pd.GetArray(i)
        if array is not None:
            point_data[array.GetName() or f"array{i}"] = vtk_to_numpy(array)
    return particles_from_arrays(_arrays_of(points, point_data), path=path, mapping=columns, notes=notes)
