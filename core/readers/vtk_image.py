"""VTK image data: XML ``.vti`` and legacy ``.vtk`` STRUCTURED_POINTS, through the vtk package.

Every point-data array becomes a Volume named after the array; an array with
several components (a vector, a tensor) becomes its Euclidean norm, named
``NAME_magnitude``; a 3-component one (a vector) carries its vector too
(``Volume.vector``, components in VTK's world axes), written as a Vec3s
grid. Cell data is skipped (it lives on cell centres, not grid
points); a file with cell data only is an error.

VTK stores points x fastest, the same [x, y, z] order as VolViz. Placement:
point (i, j, k) of the array sits at ``origin + D @ (spacing * (extent_min +
(i, j, k)))`` (VTK's TransformIndexToPhysicalPoint), with D the image's
direction matrix (identity in legacy files, which cannot store one). Lengths
stay in the file's units: give ``placement`` for Blender metres.

The vtk package is imported only when such a file is read: the core runs
without it.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from ..vtk_xml_header import check_vtk_xml_header
from .arrays import to_volume, vector_volume
from .input_checks import check_allocation, check_dtype, read_peak_bytes
from .placement import FROM_FILE, Placement

# Legacy dataset kinds VolViz does not read as grids, with what to do instead.
LEGACY_NOT_IMAGES = (
    ("IsFileUnstructuredGrid", "is an unstructured grid; import it as a mesh"),
    ("IsFilePolyData", "is polygonal data (points, lines or surfaces); import it as a mesh or particles"),
    ("IsFileStructuredGrid", "is a curvilinear structured grid; import it as a mesh"),
    ("IsFileRectilinearGrid", "is a rectilinear grid (non-uniform spacing); VolViz reads uniform image data"),
)


def _vtk(path: Path, suffix: str):
    """The few vtk modules needed, imported on first use."""
    try:
        from vtkmodules.util.misc import calldata_type
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.util.vtkConstants import VTK_STRING
        from vtkmodules.vtkCommonCore import vtkDataArray
        from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline
        from vtkmodules.vtkIOLegacy import vtkDataReader, vtkStructuredPointsReader
        from vtkmodules.vtkIOXML import vtkXMLImageDataReader
    except ImportError:
        raise VolVizError(f"reading {suffix} needs the vtk package (pip install vtk)", path=path) from None
    return {
        "calldata_type": calldata_type,
        "vtk_to_numpy": vtk_to_numpy,
        "VTK_STRING": VTK_STRING,
        "vtkDataArray": vtkDataArray,
        "WHOLE_EXTENT": vtkStreamingDemandDrivenPipeline.WHOLE_EXTENT,
        "vtkDataReader": vtkDataReader,
        "vtkStructuredPointsReader": vtkStructuredPointsReader,
        "vtkXMLImageDataReader": vtkXMLImageDataReader,
    }


@contextmanager
def _collect_errors(vtk, reader):
    """Catch the reader's (and its pipeline's and XML parser's) error messages
    instead of printing them; yields the list they are appended to."""
    messages = []

    @vtk["calldata_type"](vtk["VTK_STRING"])
    def on_error(_obj, _event, text):
        # VTK's text is "ERROR: In FILE, line N\nCLASS (ADDRESS): what went wrong"; keep what went wrong.
        lines = [line for line in str(text).splitlines() if line.strip()]
        messages.append(lines[1].split("): ", 1)[-1] if len(lines) > 1 else str(text).strip())

    tags = [(reader, reader.AddObserver("ErrorEvent", on_error))]
    executive = reader.GetExecutive()
    tags.append((executive, executive.AddObserver("ErrorEvent", on_error)))
    if hasattr(reader, "SetParserErrorObserver"):
        reader.SetParserErrorObserver(reader.GetCommand(tags[0][1]))
    try:
        yield messages
    finally:
        if hasattr(reader, "SetParserErrorObserver"):
            reader.SetParserErrorObserver(None)
        for obj, tag in tags:
            obj.RemoveObserver(tag)


def _fail_on(messages, path: Path, what: str) -> None:
    if messages:
        raise VolVizError(f"cannot read {what} ({messages[0]})", path=path)


def _check_placement(image, path: Path, names=("SPACING", "ORIGIN")) -> None:
    """A legacy file's SPACING and ORIGIN (VTK reads "nan" and "inf" as such) must be finite."""
    for name, values in zip(names, (image.GetSpacing(), image.GetOrigin()), strict=True):
        if not np.all(np.isfinite(values)):
            shown = "(" + ", ".join(f"{float(v):g}" for v in values) + ")"
            raise VolVizError(f"{name} {shown} is not three finite numbers", path=path, element=name)


def _image_affine(image) -> np.ndarray:
    """(4, 4) affine from array index (i, j, k) to VTK's physical point."""
    direction = image.GetDirectionMatrix()
    rotation = np.array([[direction.GetElement(r, c) for c in range(3)] for r in range(3)])
    spacing = np.asarray(image.GetSpacing(), dtype=np.float64)
    extent_min = np.asarray(image.GetExtent()[::2], dtype=np.float64)
    affine = np.eye(4)
    affine[:3, :3] = rotation * spacing
    affine[:3, 3] = np.asarray(image.GetOrigin(), dtype=np.float64) + rotation @ (spacing * extent_min)
    return affine


def _shape_of(extent) -> tuple[int, int, int]:
    return tuple(int(extent[2 * a + 1]) - int(extent[2 * a]) + 1 for a in range(3))


def _magnitude(values: np.ndarray) -> np.ndarray:
    """The Euclidean norm of each row of (n, components) ``values``, summed in float64 one
    component at a time: two float64 arrays at a time, where ``np.linalg.norm`` of the whole
    float64 copy holds components + 1 (75 bytes a point for three float32 components)."""
    squares = np.zeros(values.shape[0])
    for component in range(values.shape[1]):
        part = values[:, component].astype(np.float64)
        part *= part
        squares += part
    return np.sqrt(squares, out=squares)


def _volumes_from_image(vtk, image, path: Path, placement: Placement, field_name, nonfinite: str) -> list:
    shape = _shape_of(image.GetExtent())
    point_data, cell_data = image.GetPointData(), image.GetCellData()
    arrays = [point_data.GetAbstractArray(n) for n in range(point_data.GetNumberOfArrays())]
    arrays = [a for a in arrays if isinstance(a, vtk["vtkDataArray"])]
    if not arrays:
        cells = [cell_data.GetArrayName(n) for n in range(cell_data.GetNumberOfArrays())]
        if cells:
            raise VolVizError(
                f"holds cell data only ({', '.join(map(str, cells))}); VolViz reads point data", path=path
            )
        raise VolVizError("holds no point-data arrays", path=path)
    affine = placement.affine(_image_affine(image))
    volumes, names = [], []
    for number, array in enumerate(arrays):
        base = array.GetName() or (path.stem if len(arrays) == 1 else f"{path.stem}_{number}")
        components = array.GetNumberOfComponents()
        name = base if components == 1 else f"{base}_magnitude"
        names.append(name)
        if field_name and field_name not in (name, base):
            continue
        values = vtk["vtk_to_numpy"](array)
        check_dtype(values.dtype, path, name)
        if values.shape[0] != int(np.prod(shape)):
            raise VolVizError(f"{values.shape[0]} values for {shape} points", path=path, element=name)
        if components == 3:  # a vector: its magnitude carrying it (components in world axes, as VTK's)
            # Point index n = i + nx * (j + ny * k): x fastest, so (nz, ny, nx, 3) in C order.
            grid = values.reshape(shape[::-1] + (3,)).transpose(2, 1, 0, 3)
            volumes.append(vector_volume(grid, affine, path=path, field_name=base, nonfinite=nonfinite))
            continue
        if components > 1:
            values = _magnitude(values.reshape(values.shape[0], components))
        # Point index n = i + nx * (j + ny * k): x fastest, Fortran order of (nx, ny, nz).
        grid = values.reshape(shape, order="F")
        volumes.append(to_volume(grid, affine, path=path, field_name=name, nonfinite=nonfinite))
    if not volumes:
        raise VolVizError(f"no point-data array named {field_name!r} (has {', '.join(names)})", path=path)
    return volumes


def _read_image(vtk, reader, path: Path, what: str, bytes_per_voxel: int):
    """Header first (extent, allocation check at ``bytes_per_voxel``), then the data."""
    reader.SetFileName(str(path))
    with _collect_errors(vtk, reader) as messages:
        reader.UpdateInformation()
        _fail_on(messages, path, what)
        extent = reader.GetOutputInformation(0).Get(vtk["WHOLE_EXTENT"]())
        if extent is None:
            raise VolVizError(f"cannot read {what} (no extent in the header)", path=path)
        check_allocation(_shape_of(extent), path, "extent", bytes_per_voxel)
        reader.Update()
        _fail_on(messages, path, what)
    image = reader.GetOutput()
    if image is None or _shape_of(image.GetExtent()) != _shape_of(extent):
        extent = tuple(int(n) for n in extent)
        raise VolVizError(f"cannot read {what} (the data does not fill extent {extent})", path=path)
    return image


def read_vti(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
) -> list:
    """Every point-data array of a VTK XML ImageData file (``.vti``) as a Volume
    (or only the one named ``field_name``, by array name or ``NAME_magnitude``)."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    vtk = _vtk(path, ".vti")
    reader = vtk["vtkXMLImageDataReader"]()
    if not reader.CanReadFile(str(path)):
        raise VolVizError('not a VTK XML ImageData file (no <VTKFile type="ImageData"> header)', path=path)
    declared = check_vtk_xml_header(path, "ImageData")  # what VTK would crash on, or leave uninitialised
    peak = _peak_bytes(declared.arrays, declared.compressed)
    image = _read_image(vtk, reader, path, "VTK ImageData", peak)
    return _volumes_from_image(vtk, image, path, placement, field_name, nonfinite)


def read_legacy_vtk(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
) -> list:
    """Every point-data array of a legacy VTK STRUCTURED_POINTS file (``.vtk``)
    as a Volume; other legacy datasets are refused with what they are."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    vtk = _vtk(path, ".vtk")
    probe = vtk["vtkDataReader"]()
    probe.SetFileName(str(path))
    with _collect_errors(vtk, probe) as messages:
        is_image = probe.IsFileStructuredPoints()
        if not is_image:
            for test, reason in LEGACY_NOT_IMAGES:
                if getattr(probe, test)():
                    raise VolVizError(reason, path=path)
            _fail_on(messages, path, "legacy VTK header")
            raise VolVizError("not a legacy VTK STRUCTURED_POINTS file", path=path)
    with open(path, "rb") as handle:
        peak = _peak_bytes(legacy_arrays(handle.read(1 << 16)))
    image = _read_image(vtk, vtk["vtkStructuredPointsReader"](), path, "legacy VTK STRUCTURED_POINTS", peak)
    _check_legacy_binary_length(image, path)
    _check_placement(image, path)
    return _volumes_from_image(vtk, image, path, placement, field_name, nonfinite)


def _peak_bytes(arrays, compressed: bool = False) -> int:
    """Bytes a point the read peaks at: VTK holds every array at once (each ``(dtype,
    components)``), and each becomes a float32 volume; a file declaring none is counted as
    one float32 array."""
    return sum(read_peak_bytes(dtype, compressed=compressed, components=n) for dtype, n in arrays or [("float32", 1)])


# Legacy data types (vtkDataReader's names) as numpy dtypes; "bit" is counted as a byte.
LEGACY_TYPES = {
    b"bit": "uint8",
    b"unsigned_char": "uint8",
    b"char": "int8",
    b"signed_char": "int8",
    b"unsigned_short": "uint16",
    b"short": "int16",
    b"unsigned_int": "uint32",
    b"int": "int32",
    b"unsigned_long": "uint64",
    b"long": "int64",
    b"vtktypeint64": "int64",
    b"vtktypeuint64": "uint64",
    b"vtkidtype": "int64",
    b"float": "float32",
    b"double": "float64",
}
# Components of each legacy attribute keyword with a fixed count.
LEGACY_COMPONENTS = {b"VECTORS": 3, b"NORMALS": 3, b"TENSORS": 9, b"TENSORS6": 6}


def legacy_arrays(head: bytes) -> list:
    """(dtype, components) of the data arrays a legacy file declares in ``head`` (its first
    bytes: a binary file's later declarations come after data and are not seen; at least
    the first is). Unknown types count as float64."""
    arrays = []
    for line in head.split(b"\n"):
        words = line.split()
        if not words:
            continue
        word = words[0].upper()
        try:
            if word == b"SCALARS" and len(words) >= 3:
                arrays.append((LEGACY_TYPES.get(words[2].lower(), "float64"), int(words[3]) if len(words) > 3 else 1))
            elif word in LEGACY_COMPONENTS and len(words) >= 3:
                arrays.append((LEGACY_TYPES.get(words[2].lower(), "float64"), LEGACY_COMPONENTS[word]))
            elif word == b"COLOR_SCALARS" and len(words) >= 3:
                arrays.append(("float32", int(words[2])))
            elif len(words) == 4 and words[3].lower() in LEGACY_TYPES and words[1].isdigit() and words[2].isdigit():
                arrays.append((LEGACY_TYPES[words[3].lower()], int(words[1])))  # a FIELD's array line
        except ValueError:
            continue
    return [(dtype, max(1, min(n, 64))) for dtype, n in arrays]


DATA_KEYWORDS = (b"SCALARS", b"VECTORS", b"NORMALS", b"TENSORS", b"COLOR_SCALARS", b"FIELD")


def _legacy_binary_data_start(head: bytes) -> int | None:
    """Where a BINARY legacy file's first data block starts (after the line that opens it:
    LOOKUP_TABLE after SCALARS, a FIELD's first array line), or None for ASCII files."""
    lines = head.split(b"\n")
    if len(lines) < 3 or lines[2].strip().upper() != b"BINARY":
        return None
    offset = 0
    for n, line in enumerate(lines):
        offset += len(line) + 1
        word = line.strip().split(b" ")[0].upper()
        if word in DATA_KEYWORDS:
            follow = 1 if word in (b"SCALARS", b"FIELD") and n + 1 < len(lines) else 0
            return offset + sum(len(lines[n + 1 + f]) + 1 for f in range(follow))
    return None


def _check_legacy_binary_length(image, path: Path) -> None:
    """VTK zero-fills a binary legacy file's arrays when the file ends early; refuse one
    shorter than its header's data."""
    with open(path, "rb") as handle:
        head = handle.read(1 << 16)
    start = _legacy_binary_data_start(head)
    if start is None:
        return
    needed = 0
    for data in (image.GetPointData(), image.GetCellData()):
        for n in range(data.GetNumberOfArrays()):
            array = data.GetArray(n)
            if array is not None:
                needed += array.GetNumberOfTuples() * array.GetNumberOfComponents() * array.GetDataTypeSize()
    size = path.stat().st_size
    if size < start + needed:
        raise VolVizError(
            f"the file ends {start + needed - size} bytes before its binary data does ({needed} bytes of arrays "
            f"from byte {start}): cut short",
            path=path,
            element="legacy VTK data",
        )
