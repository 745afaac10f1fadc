"""Volume mesh files to FEMesh: Exodus II through ``exodus`` (every time step), the
rest through meshio (XDMF time series by step); the time steps a file holds."""

from __future__ import annotations

import re
from pathlib import Path

from .errors import ReadError, VolVizError, errors_of_kind, reading
from .exodus import exodus_times, is_exodus, read_exodus
from .fe_mesh import FEMesh, mesh_from_meshio
from .readers.input_checks import check_regular_file
from .vtk_xml_header import check_vtk_xml_header

XDMF_SUFFIXES = (".xdmf", ".xmf")


def fe_time_steps(path) -> list[float] | None:
    """The physical times of an XDMF or Exodus II time series, or None when the file
    holds one mesh.

    Read from the XML's temporal collection (``<Time Value=...>`` of each grid) or
    Exodus's ``time_whole``: the heavy data is read later, one step at a time, by the
    step that needs it.
    """
    import xml.etree.ElementTree as ET

    from .exodus import is_exodus

    path = Path(path)
    if is_exodus(path):
        try:
            times = exodus_times(path)
        except VolVizError:
            return None  # the reader reports what is wrong with it
        return times if len(times) > 1 else None
    if path.suffix.lower() not in XDMF_SUFFIXES:
        return None
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return None  # meshio's reader reports what is wrong with it
    for grid in root.iter("Grid"):
        if grid.get("GridType") == "Collection" and grid.get("CollectionType") == "Temporal":
            times = []
            for step in grid.findall("Grid"):
                time = step.find("Time")
                try:
                    times.append(float(time.get("Value")))
                except (AttributeError, TypeError, ValueError):
                    return None
            return times if len(times) > 1 else None
    return None


def _read_time_step(path: Path, step: int):
    import meshio

    reader = meshio.xdmf.TimeSeriesReader(path)
    points, cells = reader.read_points_cells()
    if not 0 <= step < reader.num_steps:
        raise VolVizError(f"time step {step} of {reader.num_steps}", path=path, element="time step")
    _time, point_data, cell_data = reader.read_data(step)
    return meshio.Mesh(points, cells, point_data=point_data, cell_data=cell_data)


NASTRAN_SUFFIXES = (".bdf", ".nas", ".fem")
_GMSH_MARKER = re.compile(rb"^\$(\w+)[ \t\r]*$", re.MULTILINE)


def _check_gmsh_sections(path: Path) -> None:
    """Every ``$Section`` of a Gmsh file must end with its ``$EndSection``: meshio reads a file
    cut inside a section, or between sections, as the sections before the cut (a mesh without
    its fields, and no word of it)."""
    with open(path, "rb") as handle:
        data = handle.read()
    open_section = None
    for match in _GMSH_MARKER.finditer(data):
        name = match.group(1).decode("latin-1")
        if open_section is None:
            if name.startswith("End"):
                raise VolVizError(f"${name} at byte {match.start()} ends no section", path=path, element=f"${name}")
            open_section = (name, match.start())
        elif name == "End" + open_section[0]:
            open_section = None
    if open_section is not None:
        name, at = open_section
        raise VolVizError(
            f"its section ${name} (from byte {at}) has no $End{name}: the file is cut short",
            path=path,
            element=f"${name}",
        )


def _check_nastran_end(path: Path) -> None:
    """Nastran bulk data ends with ENDDATA: meshio reads blank lines after BEGIN BULK until it
    finds a card, and at the end of a file cut there it waits for ever."""
    with open(path, "rb") as handle:
        data = handle.read()
    if not re.search(rb"^ENDDATA", data, re.MULTILINE):
        raise VolVizError(
            "has no ENDDATA line (where Nastran bulk data ends): the file is cut short", path=path, element="ENDDATA"
        )


# VTK's sized type names (vtktypeint64, ...), which VTK 9 writes in its legacy 4.x files too
# (PyVista's own example meshes hold them): meshio 5.3's 4.2 reader lacks them and refuses the
# file with a KeyError, its 5.1 reader has them. The same names, for the 4.2 reader.
VTK_SIZED_TYPES = {f"vtktype{kind}{bits}": f"{kind}{bits}" for kind in ("int", "uint") for bits in (8, 16, 32, 64)} | {
    "vtktypefloat32": "float32",
    "vtktypefloat64": "float64",
}


def _read_vtk_sized_types() -> None:
    from meshio.vtk import _vtk_42

    for name, dtype in VTK_SIZED_TYPES.items():
        _vtk_42.vtk_to_numpy_dtype_name.setdefault(name, dtype)


@errors_of_kind(ReadError)
def read_fe_mesh(path, *, format_name: str | None = None, notes=None, time_step: int | None = None) -> FEMesh:
    """Read a volume mesh: Exodus II with ``exodus`` (every time step), the rest with
    meshio (VTU, VTK, Gmsh, Abaqus, XDMF, Nastran, ...); ``time_step`` picks one step of
    an XDMF or Exodus time series."""
    import meshio

    path = Path(path)
    check_regular_file(path)
    if not path.is_file():
        raise VolVizError("file not found" if not path.exists() else "is a folder, not a mesh file", path=path)
    if format_name == "exodus" or (format_name is None and is_exodus(path)):
        with reading(path, "Exodus II file"):
            return read_exodus(path, time_step=time_step, notes=notes)
    suffix = path.suffix.lower()
    with reading(path, "mesh file"):
        if format_name in (None, "vtu") and suffix == ".vtu":
            check_vtk_xml_header(path, "UnstructuredGrid")  # what meshio would split or index wrongly
        if format_name == "gmsh" or (format_name is None and suffix == ".msh"):
            _check_gmsh_sections(path)
        if format_name == "nastran" or (format_name is None and suffix in NASTRAN_SUFFIXES):
            _check_nastran_end(path)
    _read_vtk_sized_types()
    try:
        if time_step is not None:
            mesh = _read_time_step(path, int(time_step))
        else:
            mesh = meshio.read(path, file_format=format_name)
    # meshio raises ReadError, KeyError, ValueError... for bad files, and exits on some.
    except MemoryError:
        raise VolVizError("reading it needs more memory than is free", path=path, element="mesh") from None
    except (Exception, SystemExit) as err:
        raise VolVizError(f"not a readable mesh ({type(err).__name__}: {err})", path=path) from None
    with reading(path, "mesh"):
        return mesh_from_meshio(mesh, path, notes)
