"""VTK XML files (``.vti``, ``.vtp``) checked in Python before VTK parses them.

VTK's XML readers take a file's word for sizes and types: a DataArray with
NumberOfComponents 10^9 or -3 aborts the process (std::bad_alloc, a vector length error),
one whose type is String where numbers are read segfaults, and a Piece whose extent is
smaller than the image's whole extent leaves the rest of the arrays uninitialised. Each of
these would take Blender down or show garbage, so the tags are read here first (the XML
part of the file, up to its appended raw data) and such a file is refused naming the file,
the tag and the reason.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from .errors import VolVizError

NUMERIC_TYPES = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Float32", "Float64")
DTYPES = {name: name.lower() for name in NUMERIC_TYPES}
# More components than any field VolViz reads (a 3x3 tensor has 9); VTK itself takes any int.
MAX_COMPONENTS = 64
# More tuples (or points, cells) than an array of VolViz's largest grid (readers.common.MAX_VOXELS).
MAX_COUNT = 1 << 33
CHUNK = 1 << 24  # bytes scanned at a time
_TAG = re.compile(
    rb"<(/?)(VTKFile|ImageData|PolyData|Piece|DataArray|PointData|CellData|FieldData|AppendedData)\b([^<>]*)>"
)
_ATTRIBUTE = re.compile(rb'([A-Za-z_]\w*)\s*=\s*"([^"]*)"')


def _tags(path: Path):
    """(closing, name, attributes) of the tags that matter, in file order, up to the
    appended data (raw bytes after it may hold anything). Read in chunks; a chunk ending
    inside a tag (a "<" with no ">" after it) is scanned up to that "<" and the rest kept
    for the next; text between tags (inline data of any length) is not kept."""
    with open(path, "rb") as handle:
        pending = b""
        while True:
            chunk = handle.read(CHUNK)
            pending += chunk
            cut = pending.rfind(b"<")
            if not chunk or cut < 0 or pending.find(b">", cut) >= 0:
                cut = len(pending)
            scan, pending = pending[:cut], pending[cut:]
            for match in _TAG.finditer(scan):
                attributes = {k.decode("latin-1"): v.decode("latin-1") for k, v in _ATTRIBUTE.findall(match.group(3))}
                yield bool(match.group(1)), match.group(2).decode(), attributes
                if match.group(2) == b"AppendedData":
                    return
            if not chunk:
                return
            if len(pending) > CHUNK:
                raise VolVizError("holds a tag longer than 16 MiB (not a VTK XML file)", path=path)


def _integer(value, path: Path, element: str, low: int, high: int) -> int:
    try:
        number = int(value)
    except (TypeError, ValueError):
        raise VolVizError(f"{value!r} is not a whole number", path=path, element=element) from None
    if not low <= number <= high:
        raise VolVizError(f"{number} is outside {low}..{high:.3g}", path=path, element=element)
    return number


def _extent(value, path: Path, element: str) -> tuple[int, ...]:
    parts = (value or "").split()
    if len(parts) != 6:
        raise VolVizError(f"{value!r} is not six whole numbers", path=path, element=element)
    extent = tuple(_integer(p, path, element, -MAX_COUNT, MAX_COUNT) for p in parts)
    if any(extent[2 * a + 1] < extent[2 * a] for a in range(3)):
        raise VolVizError(f"{extent} has an axis whose end is before its start", path=path, element=element)
    return extent


@dataclass(frozen=True)
class XmlArrays:
    """What a checked header says VTK will hold: each point- and cell-data array as (numpy
    dtype, components), and whether the blocks are compressed (decoded from a second buffer)."""

    arrays: tuple = ()
    compressed: bool = False


def check_vtk_xml_header(path, kind: str) -> XmlArrays:
    """Refuse a VTK XML file of ``kind`` ("ImageData" or "PolyData") whose tags VTK would
    crash on or fill with uninitialised memory: a DataArray's NumberOfComponents outside
    1..MAX_COMPONENTS, its NumberOfTuples (or a Piece's counts) negative or past MAX_COUNT,
    a non-numeric type where the data are numbers (String is allowed in FieldData only),
    and, for ImageData, an extent that is not six ordered whole numbers or a Piece that is
    not the whole extent (VolViz reads one piece covering the image). Returns the arrays
    the file declares (``XmlArrays``), for the allocation check."""
    path = Path(path)
    whole, pieces, section = None, [], None
    arrays, compressed = [], False
    for closing, name, attributes in _tags(path):
        if name == "VTKFile" and not closing:
            compressed = bool(attributes.get("compressor"))
            continue
        if name in ("PointData", "CellData", "FieldData"):
            section = None if closing else name
            continue
        if closing or name == "AppendedData":
            continue
        if name == "ImageData" and kind == "ImageData":
            whole = _extent(attributes.get("WholeExtent"), path, "ImageData WholeExtent")
        elif name == "Piece":
            number = len(pieces)
            extent = _extent(attributes.get("Extent"), path, f"Piece {number} Extent") if kind == "ImageData" else None
            pieces.append(extent)
            for count in ("NumberOfPoints", "NumberOfVerts", "NumberOfLines", "NumberOfStrips", "NumberOfPolys"):
                if count in attributes:
                    _integer(attributes[count], path, f"Piece {number} {count}", 0, MAX_COUNT)
        elif name == "DataArray":
            array = f"DataArray {attributes.get('Name', '(unnamed)')!r}"
            type_name = attributes.get("type")
            if type_name not in NUMERIC_TYPES and not (section == "FieldData" and type_name == "String"):
                raise VolVizError(
                    f"has type {type_name!r} where VolViz reads numbers ({', '.join(NUMERIC_TYPES)})",
                    path=path,
                    element=array,
                )
            components = _integer(
                attributes.get("NumberOfComponents", "1"), path, f"{array} NumberOfComponents", 1, MAX_COMPONENTS
            )
            if section in ("PointData", "CellData"):
                arrays.append((DTYPES[type_name], components))
            if "NumberOfTuples" in attributes:
                _integer(attributes["NumberOfTuples"], path, f"{array} NumberOfTuples", 0, MAX_COUNT)
    if kind == "ImageData" and whole is not None:
        if len(pieces) != 1 or pieces[0] != whole:
            shown = ", ".join(str(p) for p in pieces) or "none"
            raise VolVizError(
                f"its pieces ({shown}) are not one piece of the whole extent {whole}: VolViz reads "
                "ImageData of one piece (VTK leaves the rest of a smaller piece's arrays uninitialised)",
                path=path,
                element="Piece Extent",
            )
    return XmlArrays(tuple(arrays), compressed)
