"""PLY files checked before meshio reads them.

meshio loops for ever at the end of a binary PLY cut inside its header (it reads header lines
until ``end_header`` and gets empty ones at the end of the file), and reads a binary PLY whose
``element vertex`` claims more rows than the file holds on into the next element's bytes (a
particle made of face indices). So the header is read here first (the magic line, the format
line, each ``element NAME COUNT`` and ``property`` line, ``end_header``), and the data after it
is measured against it: a binary file must hold exactly the bytes its elements' rows take (list
properties walked row by row where their lengths vary), an ASCII file one line a row. A small
parser of the header only, because the library hangs or does not notice.
"""

from __future__ import annotations

import mmap
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import VolVizError

# PLY's scalar types (both spellings) as numpy dtypes, byte order added by the format.
PLY_TYPES = {
    "char": "i1", "uchar": "u1", "short": "i2", "ushort": "u2", "int": "i4", "uint": "u4", "float": "f4",
    "double": "f8", "int8": "i1", "uint8": "u1", "int16": "i2", "uint16": "u2", "int32": "i4", "uint32": "u4",
    "float32": "f4", "float64": "f8",
}  # fmt: skip
FORMATS = {"ascii": None, "binary_little_endian": "<", "binary_big_endian": ">"}
MAX_HEADER = 1 << 20  # bytes a header may take (meshio's own are a few hundred)
MAX_ROWS = 1 << 33  # rows an element may claim (readers.input_checks.MAX_VOXELS)
_COUNT = re.compile(r"[0-9]+")


@dataclass(frozen=True)
class PlyProperty:
    name: str
    dtype: str  # numpy type code, no byte order
    count_dtype: str | None = None  # a list property's count type; None for a scalar


@dataclass(frozen=True)
class PlyElement:
    name: str
    count: int
    properties: tuple


@dataclass(frozen=True)
class PlyHeader:
    format: str
    elements: tuple
    data_start: int  # the byte after end_header's line


def read_ply_header(path) -> PlyHeader:
    """The header of a PLY file, or a VolVizError naming the line that is not PLY or the cut."""
    path = Path(path)
    with open(path, "rb") as handle:
        head = handle.read(MAX_HEADER)
    end = re.search(rb"(^|\n)end_header[ \t]*\r?\n", head)
    if not head.startswith((b"ply\n", b"ply\r\n")):
        raise VolVizError(
            f"does not start with the line 'ply' (starts {head[:16]!r}): not a PLY file, or cut inside its header "
            "before end_header",
            path=path,
            element="header",
        )
    if end is None:
        where = f"in its {len(head)} bytes" if len(head) < MAX_HEADER else f"in its first {MAX_HEADER} bytes"
        raise VolVizError(
            f"has no end_header line {where}: cut inside its header, or not a PLY file", path=path, element="header"
        )
    lines = head[: end.start()].decode("ascii", "replace").splitlines()[1:]
    data_start = end.end()
    file_format, elements, current = None, [], None
    for number, line in enumerate(lines, start=2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        where = f"header line {number}"
        if words[0] == "format":
            if file_format is not None or len(words) != 3 or words[1] not in FORMATS or words[2] != "1.0":
                raise VolVizError(
                    f"format line {line.strip()!r} is not 'format ascii|binary_little_endian|binary_big_endian 1.0'",
                    path=path,
                    element=where,
                )
            file_format = words[1]
        elif words[0] == "element":
            if len(words) != 3 or not _COUNT.fullmatch(words[2]) or int(words[2]) > MAX_ROWS:
                raise VolVizError(
                    f"{line.strip()!r} is not 'element NAME COUNT' with a whole COUNT from 0 to {MAX_ROWS}",
                    path=path,
                    element=f"element {words[1] if len(words) > 1 else ''}".strip(),
                )
            current = [words[1], int(words[2]), []]
            elements.append(current)
        elif words[0] == "property":
            if current is None:
                raise VolVizError(f"property {line.strip()!r} before any element", path=path, element="property")
            if len(words) == 5 and words[1] == "list" and words[2] in PLY_TYPES and words[3] in PLY_TYPES:
                if PLY_TYPES[words[2]][0] not in "iu":
                    raise VolVizError(
                        f"list count type {words[2]!r} is not an integer type", path=path, element="property"
                    )
                current[2].append(PlyProperty(words[4], PLY_TYPES[words[3]], PLY_TYPES[words[2]]))
            elif len(words) == 3 and words[1] in PLY_TYPES:
                current[2].append(PlyProperty(words[2], PLY_TYPES[words[1]]))
            else:
                raise VolVizError(
                    f"{line.strip()!r} is not 'property TYPE NAME' or 'property list TYPE TYPE NAME' with a PLY type "
                    f"({', '.join(PLY_TYPES)})",
                    path=path,
                    element="property",
                )
        else:
            raise VolVizError(f"{line.strip()!r} is not a PLY header line", path=path, element=where)
    if file_format is None:
        raise VolVizError("has no format line", path=path, element="format")
    return PlyHeader(file_format, tuple(PlyElement(n, c, tuple(p)) for n, c, p in elements), data_start)


def check_ply_file(path) -> PlyHeader:
    """Refuse a PLY file whose header is not PLY (``read_ply_header``) or whose data is not what
    its elements declare: a binary file holding more or fewer bytes than its rows take, an ASCII
    file with another number of rows than its elements' counts (one line a row)."""
    path = Path(path)
    header = read_ply_header(path)
    size = path.stat().st_size
    if header.format == "ascii":
        _check_ascii_rows(path, header)
        return header
    order = FORMATS[header.format]
    with open(path, "rb") as handle:
        data = mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) if size else b""
        try:
            at = header.data_start
            for number, element in enumerate(header.elements):
                before = ", ".join(f"{e.name} {e.count}" for e in header.elements[:number])
                at = _binary_element_end(data, at, element, order, size, path, before)
        finally:
            if size:
                data.close()
    if at != size:
        raise VolVizError(
            f"holds {size - at} bytes after its last element "
            f"({header.elements[-1].name if header.elements else 'none'}):"
            " its element counts do not match its data",
            path=path,
            element="elements",
        )
    return header


def _refuse_short(element: PlyElement, at: int, need: int, size: int, path: Path, before: str, row=None):
    held = max(size - at, 0)
    claim = f"{element.count} rows" if row is None else f"{element.count} rows (row {row} on)"
    after = f" after the rows of element {before}" if before else ""
    raise VolVizError(
        f"element {element.name} declares {claim}, {need} bytes from byte {at}{after}, but the file holds {held} "
        "there: a count lies, or the file is cut short",
        path=path,
        element=f"element {element.name}",
    )


def _binary_element_end(data, at: int, element: PlyElement, order: str, size: int, path: Path, before: str) -> int:
    """Where ``element``'s rows end, starting at ``at``: fixed rows counted, rows with list
    properties walked (at numpy speed where every list has the first row's length)."""
    widths = [np.dtype(p.dtype).itemsize for p in element.properties]
    if all(p.count_dtype is None for p in element.properties):
        need = element.count * sum(widths)
        if at + need > size:
            _refuse_short(element, at, need, size, path, before)
        return at + need
    if element.count == 0:
        return at
    lists = [k for k, p in enumerate(element.properties) if p.count_dtype is not None]
    if len(lists) == 1:
        uniform = _uniform_list_rows(data, at, element, order, lists[0], size)
        if uniform is not None:
            return uniform
    for row in range(element.count):  # rows of varying length: one at a time
        for prop in element.properties:
            if prop.count_dtype is None:
                at += np.dtype(prop.dtype).itemsize
                continue
            width = np.dtype(prop.count_dtype).itemsize
            if at + width > size:
                _refuse_short(element, at, width, size, path, before, row)
            count = int(np.frombuffer(data, dtype=order + prop.count_dtype, count=1, offset=at)[0])
            if count < 0:
                raise VolVizError(
                    f"row {row} has a list of {count} entries", path=path, element=f"element {element.name}"
                )
            at += width + count * np.dtype(prop.dtype).itemsize
        if at > size:
            _refuse_short(element, at, 0, size, path, before, row)
    return at


def _uniform_list_rows(data, at: int, element: PlyElement, order: str, which: int, size: int) -> int | None:
    """The end of ``element``'s rows when its one list has the first row's length in every row
    (faces of one kind, as meshio writes them), checked with a strided view; else None."""
    before = sum(np.dtype(p.dtype).itemsize for p in element.properties[:which])
    after = sum(np.dtype(p.dtype).itemsize for p in element.properties[which + 1 :])
    prop = element.properties[which]
    width = np.dtype(prop.count_dtype).itemsize
    if at + before + width > size:
        return None
    first = int(np.frombuffer(data, dtype=order + prop.count_dtype, count=1, offset=at + before)[0])
    if first < 0:
        return None
    row = before + width + first * np.dtype(prop.dtype).itemsize + after
    if at + row * element.count > size:
        return None
    counts = np.ndarray(
        (element.count,), dtype=order + prop.count_dtype, buffer=data, offset=at + before, strides=(row,)
    )
    return at + row * element.count if bool(np.all(counts == first)) else None


def _check_ascii_rows(path: Path, header: PlyHeader) -> None:
    """An ASCII PLY holds one line a row: as many non-empty lines after end_header as its
    elements' counts add up to, each fixed-size row with one value a property."""
    expected = sum(e.count for e in header.elements)
    with open(path, "rb") as handle:
        handle.seek(header.data_start)
        rows = 0
        element_index, left = 0, header.elements[0].count if header.elements else 0
        for line in handle:
            words = line.split()
            if not words:
                continue
            while element_index < len(header.elements) and left == 0:
                element_index += 1
                left = header.elements[element_index].count if element_index < len(header.elements) else 0
            if element_index < len(header.elements):
                element = header.elements[element_index]
                if all(p.count_dtype is None for p in element.properties) and len(words) != len(element.properties):
                    raise VolVizError(
                        f"row {element.count - left} has {len(words)} values where its {len(element.properties)} "
                        f"properties need {len(element.properties)}: its count lies, or its rows are not its own",
                        path=path,
                        element=f"element {element.name}",
                    )
                left -= 1
            rows += 1
    if rows != expected:
        counts = ", ".join(f"{e.name} {e.count}" for e in header.elements)
        raise VolVizError(
            f"holds {rows} rows after its header where its elements ({counts}) declare {expected}: a count lies, or "
            "the file is cut short",
            path=path,
            element=f"element {header.elements[0].name}" if header.elements else "elements",
        )
