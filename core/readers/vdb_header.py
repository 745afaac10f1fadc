"""The OpenVDB file header and grid descriptors, read without bpy or openvdb.

OpenVDB reads a .vdb file missing its last byte as a grid of wrong values (the last leaf's
last value from past the end) and says nothing; VolViz reads the file's own account of where
each grid ends first and refuses a file that does not hold it. The layout (OpenVDB's
``io/Archive.cc``, ``io/File.cc``, ``io/GridDescriptor.cc``, ``MetaMap::readMeta``), all
little-endian as OpenVDB writes it:

* magic number (int64 0x56444220, " BDV"), file format version (uint32, 221 or later: OpenVDB
  reads no earlier ones), library major and minor version (uint32 each), whether the file has
  grid offsets (one byte), a compression byte only in versions 220-221, the UUID (36 ASCII
  characters);
* file metadata: a count (int32), then each entry's name and type name (strings: uint32
  length + bytes) and value (int32 byte count + bytes);
* the grid count (int32), then per grid its descriptor: unique name, grid type and instance
  parent (strings), grid position, block position and end position (int64 each). With grid
  offsets (as every file OpenVDB writes to disk has) the next descriptor starts at the
  previous grid's end position; without, only the first descriptor is read.
"""

from __future__ import annotations

import mmap
import re
import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import VolVizError

MAGIC = 0x56444220
OLDEST_FILE_VERSION = 221  # OpenVDB refuses files before FLOAT_FRUSTUM_BBOX
SELECTIVE_COMPRESSION, NODE_MASK_COMPRESSION, GRID_INSTANCING = 220, 222, 216
UUID_CHARACTERS = 36
_UUID = re.compile(rb"[0-9A-Fa-f-]{36}")
MAX_STRING = 1 << 20  # a grid name, type or metadata name longer than this is no name


@dataclass(frozen=True)
class GridDescriptor:
    """One grid as its descriptor places it: positions are byte offsets into the file."""

    name: str
    type: str
    instance_parent: str
    descriptor_position: int
    grid_position: int
    block_position: int
    end_position: int


@dataclass(frozen=True)
class VdbHeader:
    file_version: int
    library_version: tuple[int, int]
    has_grid_offsets: bool
    uuid: str
    metadata: dict  # file metadata: name -> type name
    grids: tuple  # GridDescriptor, in file order (those read: see check_vdb_file)
    grid_count: int = 0  # the grids the file says it holds


class _Reader:
    """Little-endian fields read one after another, each refused by name when the file ends first."""

    def __init__(self, data: bytes, path: Path):
        self.data, self.path, self.at = data, path, 0

    def take(self, count: int, what: str, element: str) -> bytes:
        if count < 0 or self.at + count > len(self.data):
            raise VolVizError(
                f"the file ends (at byte {len(self.data)}) inside {what}, which takes {count} bytes from byte "
                f"{self.at}: cut short, or not an OpenVDB file",
                path=self.path,
                element=element,
            )
        piece = self.data[self.at : self.at + count]
        self.at += count
        return piece

    def number(self, fmt: str, what: str, element: str) -> int:
        return struct.unpack("<" + fmt, self.take(struct.calcsize(fmt), what, element))[0]

    def string(self, what: str, element: str, limit: int = MAX_STRING) -> str:
        """A uint32 length and that many bytes of UTF-8 text (OpenVDB hands names to Python as str)."""
        length = self.number("I", f"the length of {what}", element)
        if length > limit:
            raise VolVizError(f"{what} claims {length} bytes: not a name", path=self.path, element=element)
        try:
            return self.take(length, what, element).decode("utf-8")
        except UnicodeDecodeError:
            raise VolVizError(f"{what} is not UTF-8 text", path=self.path, element=element) from None


# OpenVDB's metadata types of a fixed size (Metadata.h, Math/Vec*.h), in bytes; a value of
# another size is not one of them. Types it does not know it keeps as bytes.
METADATA_SIZES = {
    "bool": 1, "half": 2, "int32": 4, "int64": 8, "float": 4, "double": 8, "vec2i": 8, "vec2s": 8, "vec2d": 16,
    "vec3i": 12, "vec3s": 12, "vec3d": 24, "vec4i": 16, "vec4s": 16, "vec4d": 32, "mat4s": 64, "mat4d": 128,
}  # fmt: skip
COMPRESSION_FLAGS = 0b111  # OpenVDB's ZIP, active mask and Blosc flags


def _metadata(reader: _Reader, where: str, end: int) -> dict:
    """A MetaMap (int32 count, then each entry's name, type name, uint32 size and value) that
    must end by byte ``end``: {name: type name}. Names and string values are UTF-8 text, a
    value of a fixed-size type has that size."""
    count = reader.number("i", f"its {where} count", where)
    if not 0 <= count <= (end - reader.at) // 12:
        raise VolVizError(
            f"its {where} count {count} is more entries than it could hold", path=reader.path, element=where
        )
    found = {}
    for entry in range(count):
        element = f"{where} entry {entry}"
        name = reader.string("its name", element)
        kind = reader.string(f"the type of {name!r}", element)
        size = reader.number("i", f"the size of {name!r}", element)
        if kind in METADATA_SIZES and size != METADATA_SIZES[kind]:
            raise VolVizError(
                f"{name!r} of type {kind} claims {size} bytes, where a {kind} takes {METADATA_SIZES[kind]}",
                path=reader.path,
                element=element,
            )
        value = reader.take(size, f"the value of {name!r}", element)
        if kind == "string":
            try:
                value.decode("utf-8")
            except UnicodeDecodeError:
                raise VolVizError(
                    f"the value of {name!r} is not UTF-8 text", path=reader.path, element=element
                ) from None
        found[name] = kind
    if reader.at > end:
        raise VolVizError(f"its {where} runs past byte {end}", path=reader.path, element=where)
    return found


def read_vdb_header(path) -> VdbHeader:
    """The header, file metadata and grid descriptors of an OpenVDB file (see the module
    docstring), or a VolVizError naming what cannot be read."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    with open(path, "rb") as handle:
        if path.stat().st_size == 0:
            return _read(_Reader(b"", path), path, 0)
        with mmap.mmap(handle.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return _read(_Reader(data, path), path, len(data))


def _read(reader: _Reader, path: Path, size: int) -> VdbHeader:
    magic = reader.number("q", "its magic number", "magic number")
    if magic != MAGIC:
        raise VolVizError(
            f"its magic number is 0x{magic & (2**64 - 1):x}, not OpenVDB's 0x{MAGIC:x}: not an OpenVDB file",
            path=path,
            element="magic number",
        )
    version = reader.number("I", "its file version", "file version")
    if version < OLDEST_FILE_VERSION:
        raise VolVizError(
            f"file version {version} is older than {OLDEST_FILE_VERSION}, the oldest OpenVDB reads",
            path=path,
            element="file version",
        )
    library = tuple(reader.number("I", "its library version", "library version") for _ in range(2))
    offsets = reader.number("B", "its grid offsets flag", "grid offsets flag")
    if offsets not in (0, 1):
        raise VolVizError(f"its grid offsets flag is {offsets}, not 0 or 1", path=path, element="grid offsets flag")
    if SELECTIVE_COMPRESSION <= version < NODE_MASK_COMPRESSION:
        reader.take(1, "its compression flag", "compression flag")
    uuid = reader.take(UUID_CHARACTERS, "its UUID", "UUID")
    if not _UUID.fullmatch(uuid):
        raise VolVizError(f"its UUID {uuid!r} is not 36 hexadecimal digits and hyphens", path=path, element="UUID")
    metadata = _metadata(reader, "file metadata", size)
    count = reader.number("i", "its grid count", "grid count")
    if count < 0:
        raise VolVizError(f"its grid count {count} is negative", path=path, element="grid count")
    grids = []
    for number in range(count if offsets else min(count, 1)):
        grids.append(_descriptor(reader, version, number, count))
        if offsets:  # the next descriptor starts where this grid ends: its positions checked first
            grid = grids[-1]
            _check_positions(grid, size, path)
            reader.at = grid.grid_position
            _grid_metadata(reader, version, grid)
            reader.at = grid.end_position
    return VdbHeader(version, library, bool(offsets), uuid.decode("ascii"), metadata, tuple(grids), count)


def _grid_metadata(reader: _Reader, version: int, grid: GridDescriptor) -> None:
    """A grid's compression flags (from version 222) and its own metadata, which must end before
    its topology and blocks (a string OpenVDB cannot hand to Python as text, a count or size that
    lies, would fail or hang there)."""
    element = f"grid {grid.name!r}"
    if version >= NODE_MASK_COMPRESSION:
        flags = reader.number("I", "its compression flags", element)
        if flags & ~COMPRESSION_FLAGS:
            raise VolVizError(f"its compression flags {flags} are not OpenVDB's", path=reader.path, element=element)
    blocks = grid.block_position if grid.block_position else grid.end_position
    _metadata(reader, f"metadata of grid {grid.name!r}", blocks)


def _check_positions(grid: GridDescriptor, size: int, path: Path) -> None:
    """A grid's data after its descriptor, its blocks after its metadata (an instance, which has
    no blocks, aside), and its end within the file (a file cut short: OpenVDB reads it as wrong
    values)."""
    element = f"grid {grid.name!r}"
    block = grid.grid_position if grid.instance_parent and grid.block_position == 0 else grid.block_position
    if not grid.descriptor_position < grid.grid_position <= block <= grid.end_position:
        raise VolVizError(
            f"its descriptor places its data at bytes {grid.grid_position}, {grid.block_position} and "
            f"{grid.end_position} (grid, blocks, end), not in order after the descriptor at byte "
            f"{grid.descriptor_position}: the descriptor lies",
            path=path,
            element=element,
        )
    if grid.end_position > size:
        raise VolVizError(
            f"{element} ends at byte {grid.end_position}, past the end of the file, which holds {size} bytes: cut "
            "short, or its descriptor lies",
            path=path,
            element=element,
        )


def _descriptor(reader: _Reader, version: int, number: int, count: int) -> GridDescriptor:
    at = reader.at
    element = f"descriptor of grid {number} (of the {count} its grid count says)"
    name = reader.string("its grid name", element)
    element = f"descriptor of grid {name!r}"
    kind = reader.string("its grid type", element)
    parent = reader.string("its instance parent", element) if version >= GRID_INSTANCING else ""
    grid, block, end = (reader.number("q", f"its {what} position", element) for what in ("grid", "block", "end"))
    return GridDescriptor(name.split("\x1e")[0], kind, parent.split("\x1e")[0], at, grid, block, end)


def check_vdb_file(path) -> VdbHeader:
    """Refuse an OpenVDB file whose header or descriptors cannot be read, whose grids' positions
    are not in order within the file (``read_vdb_header`` checks each as it walks them), or
    whose grid count says more grids than its descriptors hold."""
    path = Path(path)
    header = read_vdb_header(path)
    if header.has_grid_offsets and len(header.grids) != header.grid_count:
        raise VolVizError(
            f"its grid count says {header.grid_count} grids, but {len(header.grids)} descriptors could be read",
            path=path,
            element="grid count",
        )
    return header
