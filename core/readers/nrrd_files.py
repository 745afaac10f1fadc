"""NRRD grids: ``.nrrd`` (attached header) and ``.nhdr`` (detached header) through pynrrd.

NRRD lists its axes fastest first, so pynrrd's default index order 'F' gives
the array as [x, y, z], VolViz's own order, with no transpose.

Placement: ``space directions`` (one world vector per axis) and ``space
origin`` (the world position of sample (0, 0, 0)), else ``spacings`` on the
axes (an unknown spacing counts as 1), else unit voxels at the origin. A
``space`` of ``left-posterior-superior`` (LPS, DICOM's patient space, which
3D Slicer and ITK write) is converted to VolViz's RAS-like world (+x right,
+y anterior, +z superior) by negating the x and y rows of the affine;
``left-anterior-superior`` negates x only; RAS, ``scanner-xyz`` and the
``3D-*-handed`` spaces are taken as they are. Lengths are in the header's
``space units`` (usually mm) and placed in metres; a header without them is taken
as metres (``Placement.scale`` overrides both).

A 4D file with an axis of 3 vector components (a ``kinds`` of ``vector``, ``3-vector``,
``covariant-vector``, ...; without kinds, the axis of size 3 with no space direction) is read
as its magnitude carrying the vector (``Volume.vector``), its components taken from the
``measurement frame`` into the space and flipped to RAS as the positions are.
"""

from __future__ import annotations

import bz2
import os
import re
import zlib
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import placed_vector_volume, placed_volume
from .input_checks import check_allocation, check_dtype, data_file_beside
from .placement import FROM_FILE, Placement

# World = LPS_TO_RAS @ LPS point: DICOM/ITK's left-posterior-superior to right-anterior-superior.
LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])
LAS_TO_RAS = np.diag([-1.0, 1.0, 1.0, 1.0])
# NRRD ``space`` values (long and short spellings) and the flip that takes each to RAS.
SPACE_TO_RAS = {
    "left-posterior-superior": LPS_TO_RAS,
    "lps": LPS_TO_RAS,
    "left-anterior-superior": LAS_TO_RAS,
    "las": LAS_TO_RAS,
    "right-anterior-superior": np.eye(4),
    "ras": np.eye(4),
    "scanner-xyz": np.eye(4),
    "3d-right-handed": np.eye(4),
    "3d-left-handed": np.eye(4),
}
ENCODINGS_READ_AS_IS = ("raw",)
# Axis kinds of a vector's components (NRRD's kinds of 3 values that transform as a direction).
VECTOR_KINDS = ("vector", "3-vector", "covariant-vector", "normal", "3-normal", "3-gradient")
REQUIRED_FIELDS = ("type", "dimension", "sizes", "encoding")


def _read_header(path: Path, fh):
    import nrrd

    try:
        return nrrd.read_header(fh)
    except (nrrd.NRRDError, ValueError, KeyError, UnicodeDecodeError) as err:
        raise VolVizError(f"unreadable NRRD header ({err})", path=path) from None


def _check_data_size(path: Path, header, fh, dtype: np.dtype) -> None:
    """Refuse data split over several files; for uncompressed data, compare the bytes on
    disk with what ``sizes`` promise (pynrrd would read a short file and fail only after
    allocating)."""
    line_skip = int(header.get("lineskip", header.get("line skip", 0)))
    byte_skip = int(header.get("byteskip", header.get("byte skip", 0)))
    data_file = header.get("datafile", header.get("data file"))
    if data_file is not None and (data_file == "LIST" or len(data_file.split()) > 1):
        raise VolVizError(
            f"data split over several files ({data_file!r}) is not supported", path=path, element="data file"
        )
    if data_file is not None:
        data_path = data_file_beside(path, data_file)
        if not data_path.is_file():
            raise VolVizError(f"data file {str(data_path)!r} not found", path=path, element="data file")
    if header.get("encoding") not in ENCODINGS_READ_AS_IS or line_skip != 0 or byte_skip < 0:
        return
    if data_file is None:
        data_path, start = path, fh.tell()
    else:
        start = 0
    where = "the file" if data_file is None else f"data file {data_file!r}"
    have = os.path.getsize(data_path) - start - byte_skip
    need = int(np.prod(header["sizes"], dtype=object)) * dtype.itemsize
    if have < need:
        raise VolVizError(
            f"truncated: sizes {tuple(int(n) for n in header['sizes'])} need {need} bytes of data, {where} has {have}",
            path=path,
            element="sizes",
        )
    if have > need:
        raise VolVizError(
            f"{where} holds {have} bytes of data but sizes {tuple(int(n) for n in header['sizes'])} need {need}: "
            "the sizes do not match the data",
            path=path,
            element="sizes",
        )


COMPRESSED = {"gzip": "gzip", "gz": "gzip", "bzip2": "bzip2", "bz2": "bzip2"}
CHUNK = 1 << 16  # compressed bytes read at a time


def _capped_decompress(path: Path, header, fh, dtype: np.dtype) -> np.ndarray | None:
    """A gzip or bzip2 NRRD's data, decompressed here a chunk at a time and never past the
    bytes its sizes hold (pynrrd decompresses the whole stream first: a few hundred KB of
    compressed zeros claiming 8^3 voxels grew to gigabytes); refused when the stream holds
    more or less than that. None for other encodings, and for skips (pynrrd reads those)."""
    kind = COMPRESSED.get(str(header.get("encoding", "")).lower())
    line_skip = int(header.get("lineskip", header.get("line skip", 0)))
    byte_skip = int(header.get("byteskip", header.get("byte skip", 0)))
    if kind is None or line_skip or byte_skip:
        return None
    sizes = tuple(int(n) for n in header["sizes"])
    need = int(np.prod(sizes, dtype=object)) * dtype.itemsize
    data_file = header.get("datafile", header.get("data file"))
    source = open(data_file_beside(path, data_file), "rb") if data_file is not None else fh
    decompressor = zlib.decompressobj(zlib.MAX_WBITS | 32) if kind == "gzip" else bz2.BZ2Decompressor()
    out, pending = bytearray(), b""
    try:
        while not decompressor.eof:
            if kind == "gzip":
                data = pending or source.read(CHUNK)
                if not data:
                    break
                out += decompressor.decompress(data, need + 1 - len(out))
                pending = decompressor.unconsumed_tail
            else:
                data = source.read(CHUNK) if decompressor.needs_input else b""
                if decompressor.needs_input and not data:
                    break
                out += decompressor.decompress(data, need + 1 - len(out))
            if len(out) > need:
                raise VolVizError(
                    f"its {kind} data decompresses to more than the {need} bytes sizes {sizes} hold: refused",
                    path=path,
                    element="data",
                )
    except (zlib.error, OSError, EOFError, ValueError) as err:
        raise VolVizError(f"cannot read the {kind} data ({err})", path=path, element="data") from None
    finally:
        if source is not fh:
            source.close()
    if len(out) < need:
        raise VolVizError(
            f"truncated: sizes {sizes} need {need} bytes of data, its {kind} stream holds {len(out)}",
            path=path,
            element="sizes",
        )
    return np.frombuffer(bytes(out), dtype=dtype).reshape(sizes, order="F")


def _check_whole_sizes(path: Path, fh) -> None:
    """Refuse a ``sizes`` line whose entries are not whole numbers as NRRD writes them (an int
    list): pynrrd reads "6.5" as 6. Read from the header's own text (the bytes before ``fh``'s
    position, where pynrrd stopped)."""
    end = fh.tell()
    fh.seek(0)
    text = fh.read(end)
    fh.seek(end)
    line = re.search(rb"^sizes:(.*)$", text, re.MULTILINE)
    if line is None:
        return
    words = line.group(1).split()
    if not all(re.fullmatch(rb"[+-]?\d+", word) for word in words):
        shown = b" ".join(words).decode("latin-1")
        raise VolVizError(
            f"sizes {shown} are not whole numbers (NRRD's sizes are an int list)", path=path, element="sizes"
        )


def _file_affine(header, path: Path) -> np.ndarray:
    """(4, 4) index-to-world affine from the header, in RAS (see the module docstring)."""
    affine = np.eye(4)
    if header.get("space directions") is not None:
        # A matrix with a NaN row per non-spatial axis, or (pynrrd's other setting) a list with None rows.
        rows = [
            np.full(3, np.nan) if row is None else np.asarray(row, dtype=np.float64)
            for row in header["space directions"]
        ]
        directions = np.array(rows) if len({row.shape for row in rows}) == 1 else np.empty((0, 0))
        if directions.shape != (3, 3) or not np.all(np.isfinite(directions)):
            raise VolVizError(
                f"expected three 3D direction vectors, got {[row.tolist() for row in rows]}",
                path=path,
                element="space directions",
            )
        # Row a of 'space directions' is the world step of axis a: column a of the affine.
        affine[:3, :3] = directions.T
    elif header.get("spacings") is not None:
        spacings = np.asarray(header["spacings"], dtype=np.float64)
        if np.any(np.isinf(spacings)):  # NRRD defines NaN as an unknown spacing, not infinity
            shown = " ".join(f"{v:g}" for v in spacings)
            raise VolVizError(f"spacings {shown} are not finite (or NaN, unknown)", path=path, element="spacings")
        affine[:3, :3] = np.diag(np.where(np.isfinite(spacings), spacings, 1.0))
    if header.get("space origin") is not None:
        origin = np.asarray(header["space origin"], dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise VolVizError(f"expected a 3D point, got {origin.tolist()}", path=path, element="space origin")
        affine[:3, 3] = origin
    space = header.get("space")
    if space is None:
        return affine
    if space.lower() not in SPACE_TO_RAS:
        raise VolVizError(
            f"space {space!r} is not a 3D space VolViz places (known: {', '.join(SPACE_TO_RAS)})",
            path=path,
            element="space",
        )
    return SPACE_TO_RAS[space.lower()] @ affine


def read_nrrd(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
) -> list:
    """One Volume from a 3D NRRD file (``.nrrd``, or ``.nhdr`` with its data file).

    The header is read and checked (3 axes, size, type, data length) before
    any voxel is read. Values are converted to float32; the field is named
    after the file's stem unless ``field_name`` is given.
    """
    import nrrd

    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    name = field_name or path.stem
    with open(path, "rb") as fh:
        header = _read_header(path, fh)
        missing = [field for field in REQUIRED_FIELDS if field not in header]
        if missing:
            raise VolVizError(f"the header has no {', '.join(missing)}", path=path, element=missing[0])
        _check_whole_sizes(path, fh)
        sizes = tuple(int(n) for n in header.get("sizes", ()))
        vector_axis = _vector_axis(header, sizes)
        spatial = header  # the three space axes' header: a vector file's without its vector axis
        if vector_axis is not None:
            spatial, sizes = _spatial_header(header, vector_axis), sizes[:vector_axis] + sizes[vector_axis + 1 :]
        if spatial.get("dimension") != 3 or len(sizes) != 3:
            kinds = f" (kinds {' '.join(header['kinds'])})" if header.get("kinds") else ""
            raise VolVizError(
                f"expected 3D data, the header gives dimension {header.get('dimension')} with sizes {sizes}{kinds}",
                path=path,
                element="dimension",
            )
        check_allocation(sizes, path, name)  # the voxel count first: before the type is looked up
        try:
            # pynrrd's own NRRD-type-to-dtype table (no public accessor in pynrrd 1.1, pinned in requirements.txt).
            dtype = nrrd.reader._determine_datatype(header)
        except KeyError:
            raise VolVizError(f"unknown NRRD type {header.get('type')!r}", path=path, element="type") from None
        except nrrd.NRRDError as err:
            raise VolVizError(f"unreadable NRRD header ({err})", path=path, element="type") from None
        check_dtype(dtype, path, name)
        compressed = str(header.get("encoding", "raw")).lower() in ("gzip", "gz", "bzip2", "bz2")
        components = 3 if vector_axis is not None else 1
        check_allocation(sizes, path, name, dtype=dtype, compressed=compressed, components=components)
        affine = _file_affine(spatial, path)
        _check_data_size(path, header, fh, dtype)
        data = _capped_decompress(path, header, fh, dtype)
        try:
            if data is None:
                data = nrrd.read_data(header, fh, str(path), index_order="F")
        except FileNotFoundError as err:
            raise VolVizError(f"data file {err.filename!r} not found", path=path, element="data file") from None
        except (nrrd.NRRDError, ValueError, OSError, EOFError, zlib.error) as err:
            raise VolVizError(
                f"cannot read the {header.get('encoding')} data ({err})", path=path, element="data"
            ) from None
    unit = _space_unit(spatial, path)
    if vector_axis is not None:
        components = _world_components(np.moveaxis(data, vector_axis, -1), header, path)
        return [placed_vector_volume(components, placement, affine, unit, path=path, field_name=name,
                                     nonfinite=nonfinite)]  # fmt: skip
    return [placed_volume(data, placement, affine, unit, path=path, field_name=name, nonfinite=nonfinite)]


def _vector_axis(header, sizes) -> int | None:
    """The axis of a 4D file's vector components: of size 3 and a vector kind (or, without
    kinds, the one axis of size 3 with no space direction); None for any other file."""
    if header.get("dimension") != 4 or len(sizes) != 4:
        return None
    kinds = [str(k).lower() for k in header.get("kinds", [])]
    if kinds:
        axes = [a for a, k in enumerate(kinds) if k in VECTOR_KINDS and sizes[a] == 3]
    else:
        directions = header.get("space directions")
        if directions is None:
            return None
        axes = [
            a for a, row in enumerate(directions) if sizes[a] == 3 and (row is None or not np.all(np.isfinite(row)))
        ]
    return axes[0] if len(axes) == 1 else None


def _spatial_header(header, axis: int) -> dict:
    """The header of the three spatial axes (the vector axis taken out), as a 3D file's."""
    spatial = dict(header)
    spatial["dimension"] = 3
    for key in ("sizes", "kinds", "spacings", "space directions"):
        if header.get(key) is not None:
            values = list(header[key])
            spatial[key] = values[:axis] + values[axis + 1 :]
            if key == "space directions":
                spatial[key] = np.array([np.asarray(row, dtype=np.float64) for row in spatial[key]])
    return spatial


def _world_components(components: np.ndarray, header, path) -> np.ndarray:
    """Vector components in VolViz's world axes: from the ``measurement frame`` (its columns
    the frame's axes in the space) into the space, then the space's flip to RAS."""
    matrix = np.eye(3)
    frame = header.get("measurement frame")
    if frame is not None:
        frame = np.asarray(frame, dtype=np.float64)
        if frame.shape != (3, 3) or not np.all(np.isfinite(frame)):
            raise VolVizError(f"expected a 3x3 measurement frame, got {frame.tolist()}", path=path,
                              element="measurement frame")  # fmt: skip
        matrix = frame.T  # pynrrd gives the frame's vectors as rows
    space = header.get("space")
    if space is not None and space.lower() in SPACE_TO_RAS:
        matrix = SPACE_TO_RAS[space.lower()][:3, :3] @ matrix
    if np.allclose(matrix, np.eye(3)):
        return components
    return (components.astype(np.float64) @ matrix.T).astype(
        components.dtype if components.dtype.kind == "f" else np.float64
    )


def _space_unit(header, path) -> str:
    """The header's ``space units`` when every axis has the same one, "" when there are none."""
    units = [str(u).strip() for u in header.get("space units", []) if str(u).strip()]
    if not units:
        return ""
    if len(set(units)) > 1:
        raise VolVizError(f"space units differ between axes ({', '.join(units)})", path=path, element="space units")
    return units[0]
