"""VTK XML files (``.vti``, ``.vtp``, ``.vtu``) checked in Python before VTK or meshio parse them.

VTK's XML readers take a file's word for sizes and types: a DataArray with
NumberOfComponents 10^9 or -3 aborts the process (std::bad_alloc, a vector length error),
one whose type is String where numbers are read segfaults, a Piece whose extent is smaller
than the image's whole extent leaves the rest of the arrays uninitialised, and a Piece whose
NumberOfPoints is 2e9 makes VTK allocate 48 GB for its points (and abort). VTK also reads the
first 120 of an array's 500 values for 120 points, a NaN Spacing as 1; meshio splits a .vtu's
cell data by its cells and drops what is left, and indexes a cell's nodes back from its offset
by its type's node count whatever the offsets say. Each of these would take Blender down or
show other data than the file's, so the tags are read here first (the XML part of the file, up
to its appended raw data), each array's size is compared with what the file holds of it (the
values of an ASCII array, the byte count in the header of a binary or appended block, or, when
compressed, its blocks' sizes), and such a file is refused naming the file, the tag and the
reason.
"""

from __future__ import annotations

import base64
import re
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import VolVizError

NUMERIC_TYPES = ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Float32", "Float64")
DTYPES = {name: name.lower() for name in NUMERIC_TYPES}
# More components than any field VolViz reads (a 3x3 tensor has 9); VTK itself takes any int.
MAX_COMPONENTS = 64
# More tuples (or points, cells) than an array of VolViz's largest grid (readers.input_checks.MAX_VOXELS).
MAX_COUNT = 1 << 33
CHUNK = 1 << 24  # bytes scanned at a time
DATASETS = ("ImageData", "PolyData", "UnstructuredGrid")
# Sections whose arrays hold one tuple a point, a cell, or a cell of one kind (PolyData).
POINT_SECTIONS = ("PointData", "Points")
CELL_SECTIONS = ("CellData",)
TOPOLOGY_SECTIONS = ("Cells", "Verts", "Lines", "Strips", "Polys")
_TAG = re.compile(
    rb"<(/?)(VTKFile|ImageData|PolyData|UnstructuredGrid|Piece|DataArray|PointData|CellData|FieldData|Points|Cells"
    rb"|Verts|Lines|Strips|Polys|InformationKey|AppendedData)\b([^<>]*)>"
)
_ATTRIBUTE = re.compile(rb'([A-Za-z_]\w*)\s*=\s*"([^"]*)"')
_SPACE = np.frombuffer(b" \t\n\r\f\v", dtype=np.uint8)
# VTK's fixed-size cell types (vtkCellType.h) and their node counts; the others (polygons,
# polyhedra, Lagrange cells) have as many as their offsets say.
CELL_TYPE_NODES = {
    1: ("vertex", 1), 3: ("line", 2), 5: ("triangle", 3), 8: ("pixel", 4), 9: ("quad", 4), 10: ("tetra", 4),
    11: ("voxel", 8), 12: ("hexahedron", 8), 13: ("wedge", 6), 14: ("pyramid", 5), 21: ("line3", 3),
    22: ("triangle6", 6), 23: ("quad8", 8), 24: ("tetra10", 10), 25: ("hexahedron20", 20), 26: ("wedge15", 15),
    27: ("pyramid13", 13), 28: ("quad9", 9), 29: ("hexahedron27", 27), 32: ("wedge18", 18),
}  # fmt: skip
# A compressed array decoded here (for the cells check) is refused past this many bytes.
MAX_DECODED = 1 << 31


@dataclass
class _Array:
    """One DataArray as the scan finds it: where it is, what it declares, what the file holds."""

    name: str
    section: str | None
    piece: int
    type_name: str
    components: int
    data_format: str
    offset: int | None
    tuples: int | None  # its NumberOfTuples, where given
    tag_end: int  # the file offset just past its opening tag (inline data starts there)
    text_end: int | None = None  # where its closing tag starts (inline data ends there)
    tokens: int = 0  # whitespace-separated words of inline text (ASCII values)


@dataclass
class _Scan:
    version: str = ""
    compressor: str = ""
    header_type: str = "UInt32"
    byte_order: str = "LittleEndian"
    dataset: str | None = None
    whole: tuple | None = None
    pieces: list = field(default_factory=list)  # dicts of the Piece attributes (Extent parsed)
    arrays: list = field(default_factory=list)
    appended_encoding: str | None = None
    appended_start: int | None = None  # the file offset just past the AppendedData tag


def _events(path: Path):
    """("tag", closing, name, attributes, start, end) of the tags that matter and ("text",
    start, bytes) of the text between them, in file order, up to the appended data (raw bytes
    after it may hold anything). Read in chunks; a chunk ending inside a tag (a "<" with no ">"
    after it) is scanned up to that "<" and the rest kept for the next; text between tags
    (inline data of any length) is handed on a chunk at a time and not kept."""
    with open(path, "rb") as handle:
        pending, base = b"", 0  # base: the file offset of pending[0]
        while True:
            chunk = handle.read(CHUNK)
            pending += chunk
            cut = pending.rfind(b"<")
            if not chunk or cut < 0 or pending.find(b">", cut) >= 0:
                cut = len(pending)
            scan, pending = pending[:cut], pending[cut:]
            previous = 0
            for match in _TAG.finditer(scan):
                if match.start() > previous:
                    yield "text", base + previous, scan[previous : match.start()]
                attributes = {k.decode("latin-1"): v.decode("latin-1") for k, v in _ATTRIBUTE.findall(match.group(3))}
                closing, name = bool(match.group(1)), match.group(2).decode()
                self_closing = match.group(3).rstrip().endswith(b"/")
                yield "tag", closing, name, attributes, base + match.start(), base + match.end()
                if self_closing and not closing:
                    yield "tag", True, name, {}, base + match.end(), base + match.end()
                previous = match.end()
                if name == "AppendedData" and not closing:
                    return
            if len(scan) > previous:
                yield "text", base + previous, scan[previous:]
            base += len(scan)
            if not chunk:
                return
            if len(pending) > CHUNK:
                raise VolVizError("holds a tag longer than 16 MiB (not a VTK XML file)", path=path)


def _words(text: bytes) -> tuple[int, bool, bool]:
    """(whitespace-separated words in ``text``, whether it starts and ends inside one)."""
    if not text:
        return 0, False, False
    space = np.isin(np.frombuffer(text, dtype=np.uint8), _SPACE)
    starts = int(np.count_nonzero(~space[1:] & space[:-1])) + int(not space[0])
    return starts, not space[0], not space[-1]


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


def _finite_numbers(value, count: int, path: Path, element: str) -> None:
    """An attribute of ``count`` finite numbers (VTK reads "nan" as its default, 1 or 0)."""
    parts = (value or "").split()
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        numbers = []
    if len(numbers) != count or not all(np.isfinite(numbers)):
        raise VolVizError(f"{value!r} is not {count} finite numbers", path=path, element=element)


@dataclass(frozen=True)
class XmlArrays:
    """What a checked header says VTK will hold: each point- and cell-data array as (numpy
    dtype, components), whether the blocks are compressed (decoded from a second buffer), and
    the bytes of every array the file declares (what VTK allocates)."""

    arrays: tuple = ()
    compressed: bool = False
    declared_bytes: int = 0


def _scan(path: Path, kind: str) -> _Scan:
    """The tags of the file, checked one by one (see ``check_vtk_xml_header``)."""
    scan = _Scan()
    stack: list[str] = []
    current: _Array | None = None
    tail_inside = False  # the last text piece of the current array ended inside a word
    for event in _events(path):
        if event[0] == "text":
            if current is not None and stack and stack[-1] == "DataArray":
                _, start, text = event
                words, starts_inside, ends_inside = _words(text)
                current.tokens += words - int(tail_inside and starts_inside and words > 0)
                tail_inside = ends_inside if words else tail_inside and not text
            continue
        _, closing, name, attributes, start, end = event
        if closing:
            if name == "DataArray" and current is not None:
                current.text_end = start
                scan.arrays.append(current)
                current = None
            if stack and stack[-1] == name:
                stack.pop()
            continue
        stack.append(name)
        section = next((s for s in reversed(stack[:-1]) if s in POINT_SECTIONS + CELL_SECTIONS + TOPOLOGY_SECTIONS
                        + ("FieldData",)), None)  # fmt: skip
        if name == "VTKFile":
            scan.compressor = attributes.get("compressor", "")
            scan.header_type = attributes.get("header_type", "UInt32")
            scan.byte_order = attributes.get("byte_order", "LittleEndian")
            scan.version = attributes.get("version", "")
            if scan.header_type not in ("UInt32", "UInt64"):
                raise VolVizError(f"header_type {scan.header_type!r} is not UInt32 or UInt64", path=path)
        elif name in DATASETS:
            scan.dataset = name
            if name == "ImageData" and kind == "ImageData":
                scan.whole = _extent(attributes.get("WholeExtent"), path, "ImageData WholeExtent")
                for attribute, count in (("Spacing", 3), ("Origin", 3), ("Direction", 9)):
                    if attribute in attributes:
                        _finite_numbers(attributes[attribute], count, path, f"ImageData {attribute}")
        elif name == "Piece":
            number = len(scan.pieces)
            piece = {"Extent": None}
            if kind == "ImageData":
                piece["Extent"] = _extent(attributes.get("Extent"), path, f"Piece {number} Extent")
            for count in (
                "NumberOfPoints",
                "NumberOfCells",
                "NumberOfVerts",
                "NumberOfLines",
                "NumberOfStrips",
                "NumberOfPolys",
            ):
                if count in attributes:
                    piece[count] = _integer(attributes[count], path, f"Piece {number} {count}", 0, MAX_COUNT)
            scan.pieces.append(piece)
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
            tuples = None
            if "NumberOfTuples" in attributes:
                tuples = _integer(attributes["NumberOfTuples"], path, f"{array} NumberOfTuples", 0, MAX_COUNT)
            offset = None
            if "offset" in attributes:
                offset = _integer(attributes["offset"], path, f"{array} offset", 0, 1 << 62)
            current = _Array(
                attributes.get("Name", "(unnamed)"),
                section,
                len(scan.pieces) - 1,
                type_name,
                components,
                attributes.get("format", "ascii"),
                offset,
                tuples,
                end,
            )
            tail_inside = False
        elif name == "AppendedData":
            scan.appended_encoding = attributes.get("encoding", "base64")
            scan.appended_start = end
    return scan


def check_vtk_xml_header(path, kind: str) -> XmlArrays:
    """Refuse a VTK XML file of ``kind`` ("ImageData", "PolyData" or "UnstructuredGrid") whose
    tags VTK would crash on, fill with uninitialised memory or read as other data, or that meshio
    would misread: a DataArray's NumberOfComponents outside 1..MAX_COMPONENTS, its NumberOfTuples
    (or a Piece's counts) negative or past MAX_COUNT, a non-numeric type where the data are
    numbers (String is allowed in FieldData only), an array holding more or fewer values than
    its points, cells or tuples need; for ImageData, an extent that is not six ordered whole
    numbers, a Piece that is not the whole extent (VolViz reads one piece covering the image),
    a Spacing, Origin or Direction that is not finite; for UnstructuredGrid, a cell whose node
    count (by its offsets) is not its type's. Returns the arrays the file declares
    (``XmlArrays``), for the allocation check."""
    path = Path(path)
    scan = _scan(path, kind)
    if kind == "ImageData" and scan.whole is not None:
        pieces = [p["Extent"] for p in scan.pieces]
        if len(pieces) != 1 or pieces[0] != scan.whole:
            shown = ", ".join(str(p) for p in pieces) or "none"
            raise VolVizError(
                f"its pieces ({shown}) are not one piece of the whole extent {scan.whole}: VolViz reads "
                "ImageData of one piece (VTK leaves the rest of a smaller piece's arrays uninitialised)",
                path=path,
                element="Piece Extent",
            )
    declared = _check_sizes(scan, path, kind)
    if kind == "UnstructuredGrid":
        _check_cells(scan, path)
    arrays = tuple((DTYPES[a.type_name], a.components) for a in scan.arrays if a.section in ("PointData", "CellData"))
    return XmlArrays(arrays, bool(scan.compressor), declared)


def _expected_tuples(array: _Array, scan: _Scan, kind: str) -> tuple[int, str] | None:
    """(tuples the array must hold, what says so) by its section and Piece, or None where the
    file does not say (a topology's connectivity, field data without NumberOfTuples)."""
    if array.tuples is not None:
        return array.tuples, f"its NumberOfTuples {array.tuples}"
    if not 0 <= array.piece < len(scan.pieces):
        return None
    piece = scan.pieces[array.piece]
    number = array.piece
    if kind == "ImageData" and piece.get("Extent") is not None:
        extent = piece["Extent"]
        dims = [extent[2 * a + 1] - extent[2 * a] + 1 for a in range(3)]
        points = int(np.prod(dims))
        cells = int(np.prod([d - 1 for d in dims if d > 1])) if any(d > 1 for d in dims) else 1
    else:
        points = piece.get("NumberOfPoints")
        if kind == "PolyData":
            parts = [piece.get(c) for c in ("NumberOfVerts", "NumberOfLines", "NumberOfStrips", "NumberOfPolys")]
            cells = sum(p or 0 for p in parts)
        else:
            cells = piece.get("NumberOfCells")
    image = kind == "ImageData"
    points_say = "its Extent" if image else "NumberOfPoints"
    cells_say = (
        "its Extent" if image else "NumberOfVerts, Lines, Strips, Polys" if kind == "PolyData" else "NumberOfCells"
    )
    if array.section in POINT_SECTIONS and points is not None:
        return points, f"the {points} points of Piece {number} ({points_say})"
    if array.section in CELL_SECTIONS + ("Cells",) and cells is not None:
        if array.section == "CellData" or array.name in ("types", "offsets"):
            return cells, f"the {cells} cells of Piece {number} ({cells_say})"
    polydata = {
        "Verts": "NumberOfVerts",
        "Lines": "NumberOfLines",
        "Strips": "NumberOfStrips",
        "Polys": "NumberOfPolys",
    }
    if array.section in polydata and array.name == "offsets" and piece.get(polydata[array.section]) is not None:
        count = piece[polydata[array.section]]
        return count, f"the {count} {array.section.lower()} of Piece {number} ({polydata[array.section]})"
    return None


def _word_dtype(scan: _Scan) -> np.dtype:
    return np.dtype(
        ("<" if scan.byte_order == "LittleEndian" else ">") + ("u4" if scan.header_type == "UInt32" else "u8")
    )


def _read_at(path: Path, start: int, count: int) -> bytes:
    with open(path, "rb") as handle:
        handle.seek(start)
        return handle.read(count)


def _appended_base(scan: _Scan, path: Path) -> int:
    """The file offset of the first byte after the appended data's "_" marker."""
    if scan.appended_start is None:
        raise VolVizError(
            "cannot read its appended arrays: the file has no AppendedData (cut short?)",
            path=path,
            element="AppendedData",
        )
    head = _read_at(path, scan.appended_start, 4096)
    marker = head.find(b"_")
    if marker < 0 or head[:marker].strip():
        raise VolVizError("cannot read its AppendedData: it does not start with '_'", path=path, element="AppendedData")
    return scan.appended_start + marker + 1


def _block_header(array: _Array, scan: _Scan, path: Path, size: int) -> tuple[np.ndarray, int, int]:
    """(the header words of a binary or appended block, where its header's bytes start, and in
    which encoding: 0 raw, 1 base64). Compressed: [blocks, block size, last block size,
    compressed sizes...]; otherwise [bytes]. Words beyond what the file holds are refused."""
    words = _word_dtype(scan)
    base64_text = array.data_format == "binary" or scan.appended_encoding != "raw"
    if array.data_format == "binary":
        start = array.tag_end
    else:
        if array.offset is None:
            raise VolVizError("is appended but has no offset", path=path, element=f"DataArray {array.name!r}")
        start = _appended_base(scan, path) + array.offset
    lead = 3 if scan.compressor else 1

    def header_words(count: int) -> np.ndarray:
        if base64_text:
            chars = 4 * -(-count * words.itemsize // 3)
            text = re.sub(rb"\s", b"", _read_at(path, start, chars + 256))[:chars]
            try:
                raw = base64.b64decode(text + b"=" * (-len(text) % 4))
            except ValueError:
                raw = b""
        else:
            raw = _read_at(path, start, count * words.itemsize)
        if len(raw) < count * words.itemsize:
            raise VolVizError(
                f"cannot read its block header: the file ends first ({size} bytes)",
                path=path,
                element=f"DataArray {array.name!r}",
            )
        return np.frombuffer(raw[: count * words.itemsize], dtype=words)

    header = header_words(lead)
    if scan.compressor:
        blocks = int(header[0])
        if blocks > MAX_COUNT // 1024:
            raise VolVizError(
                f"its block header claims {blocks} compressed blocks", path=path, element=f"DataArray {array.name!r}"
            )
        header = header_words(lead + blocks)
    return header, start, int(base64_text)


def _held_bytes(array: _Array, scan: _Scan, path: Path, size: int, spans=None) -> int:
    """The uncompressed bytes a binary or appended array's block holds, by its header; its
    (compressed) bytes refused when they run past the end of the file. ``spans`` collects
    (start, file order, end, name) of each block."""
    header, start, encoded = _block_header(array, scan, path, size)
    word = _word_dtype(scan).itemsize
    if scan.compressor:
        blocks, block, last = (int(v) for v in header[:3])
        stored = int(header[3:].sum(dtype=np.uint64))
        held = 0 if blocks == 0 else (blocks - 1) * block + (last or block)
        header_bytes = (3 + blocks) * word
    else:
        held = stored = int(header[0])
        header_bytes = word
    if not encoded:
        span = header_bytes + stored
    elif scan.compressor:  # the header and the blocks are encoded apart
        span = 4 * -(-header_bytes // 3) + 4 * -(-stored // 3)
    else:
        span = 4 * -(-(header_bytes + stored) // 3)
    if start + span > size:
        raise VolVizError(
            f"cannot read its block of {stored} bytes from byte {start}: it runs past the end of the file "
            f"({size} bytes)",
            path=path,
            element=f"DataArray {array.name!r}",
        )
    if spans is not None:
        spans.append((start, len(spans), start + span, array.name))
    return held


def _check_sizes(scan: _Scan, path: Path, kind: str) -> int:
    """Each array's values against what its section and Piece say it holds; returns the bytes
    all the arrays declare."""
    size = path.stat().st_size
    declared_total = 0
    spans: list = []
    for array in scan.arrays:
        expected = _expected_tuples(array, scan, kind)
        itemsize = np.dtype(DTYPES.get(array.type_name, "uint8")).itemsize
        if expected is not None:
            declared_total += expected[0] * array.components * itemsize
        if array.type_name == "String":
            continue
        if array.data_format == "ascii":
            held = array.tokens
        elif array.data_format in ("binary", "appended"):
            held_bytes = _held_bytes(array, scan, path, size, spans if array.data_format == "appended" else None)
            held = held_bytes // itemsize
            if held_bytes % itemsize:
                raise VolVizError(
                    f"holds {held_bytes} bytes, not a whole number of {array.type_name} values",
                    path=path,
                    element=f"DataArray {array.name!r}",
                )
        else:
            raise VolVizError(
                f"has format {array.data_format!r} (ascii, binary or appended)",
                path=path,
                element=f"DataArray {array.name!r}",
            )
        if expected is None:
            continue
        tuples, because = expected
        need = tuples * array.components
        if held != need:
            parts = f" ({tuples} x {array.components} components)" if array.components > 1 else ""
            raise VolVizError(
                f"holds {held} values where {because} need {need}{parts}: the header does not match the data",
                path=path,
                element=f"DataArray {array.name!r}",
            )
    _check_disjoint(spans, path)
    return declared_total


def _check_disjoint(spans, path: Path) -> None:
    """Appended blocks must not share bytes: an offset pointing into another array's block reads
    that array's values (of the same size, without complaint) as this one's."""
    reach = None
    for start, _, end, name in sorted(spans):  # by start, then file order: the later one is named
        if reach is not None and start < reach[0]:
            raise VolVizError(
                f"its appended block (bytes {start} to {end}) overlaps DataArray {reach[1]!r}'s: its offset lies",
                path=path,
                element=f"DataArray {name!r}",
            )
        if reach is None or end > reach[0]:
            reach = (end, name)


def _values(array: _Array, scan: _Scan, path: Path) -> np.ndarray | None:
    """The values of a (small) array, decoded here; None where the compressor is one Python
    does not ship (LZ4)."""
    dtype = np.dtype(DTYPES[array.type_name]).newbyteorder("<" if scan.byte_order == "LittleEndian" else ">")
    if array.data_format == "ascii":
        text = _read_at(path, array.tag_end, (array.text_end or array.tag_end) - array.tag_end)
        return np.array(text.split(), dtype=np.float64)
    decompress = {"": None, "vtkZLibDataCompressor": zlib.decompress}
    if scan.compressor == "vtkLZMADataCompressor":
        import lzma

        decompress["vtkLZMADataCompressor"] = lzma.decompress
    if scan.compressor not in decompress:
        return None
    size = path.stat().st_size
    header, start, encoded = _block_header(array, scan, path, size)
    word = _word_dtype(scan).itemsize
    if scan.compressor:
        blocks = int(header[0])
        header_bytes = (3 + blocks) * word
        stored = [int(v) for v in header[3:]]
    else:
        header_bytes = word
        stored = [int(header[0])]
    if encoded:
        end = array.text_end if array.data_format == "binary" else size
        text = re.sub(rb"\s", b"", _read_at(path, start, (end or size) - start))
        if scan.compressor:  # the header and the blocks are encoded apart
            header_chars = 4 * -(-header_bytes // 3)
            body = text[header_chars : header_chars + 4 * -(-sum(stored) // 3)]
            data = base64.b64decode(body + b"=" * (-len(body) % 4))
        else:
            data = base64.b64decode(text[: 4 * -(-(header_bytes + stored[0]) // 3)])[header_bytes:]
    else:
        data = _read_at(path, start + header_bytes, sum(stored))
    if scan.compressor:
        pieces, at = [], 0
        for length in stored:
            pieces.append(decompress[scan.compressor](data[at : at + length]))
            at += length
            if sum(len(p) for p in pieces) > MAX_DECODED:
                raise VolVizError("decodes past 2 GiB", path=path, element=f"DataArray {array.name!r}")
        data = b"".join(pieces)
    data = data[: len(data) // dtype.itemsize * dtype.itemsize]
    return np.frombuffer(data, dtype=dtype)


def _decoded(array: _Array, scan: _Scan, path: Path) -> np.ndarray | None:
    """``_values``, its decoders' failures (text that is not numbers, bad base64, a damaged
    compressed block) refused naming the array."""
    import binascii
    import lzma

    try:
        return _values(array, scan, path)
    except (ValueError, binascii.Error, zlib.error, lzma.LZMAError) as err:
        raise VolVizError(f"cannot read its values ({err})", path=path, element=f"DataArray {array.name!r}") from None


def _check_cells(scan: _Scan, path: Path) -> None:
    """Each cell's node count (its offsets' steps) against its type's, the offsets rising to
    the connectivity's length, piece by piece."""
    for piece in range(len(scan.pieces)):
        cells = {a.name: a for a in scan.arrays if a.section == "Cells" and a.piece == piece}
        if not {"connectivity", "offsets", "types"} <= set(cells):
            continue
        offsets, types = _decoded(cells["offsets"], scan, path), _decoded(cells["types"], scan, path)
        if offsets is None or types is None or len(offsets) != len(types):
            continue
        offsets, types = offsets.astype(np.int64), types.astype(np.int64)
        connectivity = cells["connectivity"]
        if connectivity.data_format == "ascii":
            nodes = connectivity.tokens
        else:
            itemsize = np.dtype(DTYPES[connectivity.type_name]).itemsize
            nodes = _held_bytes(connectivity, scan, path, path.stat().st_size) // itemsize
        counts = np.diff(np.concatenate([[0], offsets]))
        if len(offsets) and (np.any(counts < 0) or offsets[-1] != nodes):
            raise VolVizError(
                f"its cell offsets do not rise to the {nodes} node indices of its connectivity "
                f"(the last is {int(offsets[-1])})",
                path=path,
                element=f"Piece {piece} Cells",
            )
        for code, (name, count) in CELL_TYPE_NODES.items():
            wrong = np.flatnonzero((types == code) & (counts != count))
            if len(wrong):
                cell = int(wrong[0])
                raise VolVizError(
                    f"cell {cell} has {int(counts[cell])} nodes by its offsets, where its type {name} ({code}) has "
                    f"{count} ({len(wrong)} such cells)",
                    path=path,
                    element=f"Piece {piece} Cells",
                )
