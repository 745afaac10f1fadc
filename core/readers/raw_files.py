"""Raw binary grids (``.raw``, ``.bin``): voxels only, the layout given by the user.

The file is memory-mapped, checked to hold exactly ``header_bytes`` plus the
voxels, and converted to float32. It carries no placement: voxel size and
origin come from ``placement`` (default 1 and 0).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import to_volume
from .input_checks import check_allocation, check_dtype
from .placement import FROM_FILE, Placement

BYTE_ORDERS = {"little": "<", "big": ">"}
# 'x-fastest': x varies fastest on disk (Fortran order of (nx, ny, nz), as C code writing data[z][y][x]
# does); 'z-fastest': z varies fastest (C order of (nx, ny, nz), as numpy's tofile of an [x, y, z] array).
ORDERS = {"x-fastest": "F", "z-fastest": "C"}


def _whole_number(value) -> int | None:
    """``value`` as an int when it is a whole number (an int, a float with no fraction, a
    string of digits), None otherwise (6.9 is not read as 6)."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return int(value) if np.isfinite(value) and float(value).is_integer() else None
    if isinstance(value, str) and re.fullmatch(r"\s*[+-]?\d+\s*", value):
        return int(value)
    return None


def _layout(path: Path, shape, dtype, byte_order: str, header_bytes, order: str):
    """Validated (shape, dtype, header_bytes, numpy order) of the user's description."""
    if shape is None or dtype is None:
        missing = " and ".join(n for n, v in (("shape", shape), ("dtype", dtype)) if v is None)
        raise VolVizError(
            f"a raw file does not say its layout: give {missing} (e.g. shape=(nx, ny, nz), dtype='uint16')", path=path
        )
    try:
        given = tuple(shape)
    except TypeError:
        given = (shape,)
    shape = tuple(_whole_number(n) for n in given)
    if None in shape:
        shown = "(" + ", ".join(str(n) for n in given) + ")"
        raise VolVizError(
            f"shape must be three whole numbers (nx, ny, nz), got {shown}: a fraction of a voxel is no size",
            path=path,
            element="shape",
        )
    if len(shape) != 3:
        raise VolVizError(f"expected a 3D shape (nx, ny, nz), got {shape}", path=path, element="shape")
    try:
        dtype = np.dtype(dtype)
    except (TypeError, ValueError):
        raise VolVizError(
            f"unknown dtype {dtype!r} (a numpy dtype name such as 'uint16' or 'float32')", path=path, element="dtype"
        ) from None
    check_dtype(dtype, path, "dtype")
    if byte_order not in BYTE_ORDERS:
        raise VolVizError(
            f"byte_order must be one of {tuple(BYTE_ORDERS)}, got {byte_order!r}", path=path, element="byte_order"
        )
    if order not in ORDERS:
        raise VolVizError(f"order must be one of {tuple(ORDERS)}, got {order!r}", path=path, element="order")
    if isinstance(header_bytes, bool) or not isinstance(header_bytes, int | np.integer) or header_bytes < 0:
        raise VolVizError(
            f"header_bytes must be an integer >= 0, got {header_bytes!r}", path=path, element="header_bytes"
        )
    return shape, dtype.newbyteorder(BYTE_ORDERS[byte_order]), int(header_bytes), ORDERS[order]


def read_raw(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
    shape=None,
    dtype=None,
    byte_order: str = "little",
    header_bytes: int = 0,
    order: str = "x-fastest",
) -> list:
    """One Volume from a raw binary file.

    shape : (nx, ny, nz) voxels along x, y, z (required)
    dtype : numpy dtype name of one voxel, e.g. 'uint8', 'int16', 'float32' (required)
    byte_order : 'little' or 'big' (ignored for one-byte types)
    header_bytes : bytes to skip before the first voxel
    order : 'x-fastest' (default) or 'z-fastest', which axis varies fastest on disk
    """
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    shape, dtype, header_bytes, numpy_order = _layout(path, shape, dtype, byte_order, header_bytes, order)
    name = field_name or path.stem
    check_allocation(shape, path, name, dtype=dtype)
    need = header_bytes + int(np.prod(shape)) * dtype.itemsize
    have = path.stat().st_size
    layout = f"{header_bytes} header bytes + {shape} x {dtype.itemsize}-byte {dtype.name}"
    if have < need:
        raise VolVizError(f"truncated: {layout} need {need} bytes, the file has {have}", path=path)
    if have > need:
        raise VolVizError(
            f"the file has {have} bytes but {layout} make {need}: shape, dtype or header_bytes do not match the file",
            path=path,
        )
    try:
        array = np.memmap(path, dtype=dtype, mode="r", offset=header_bytes, shape=shape, order=numpy_order)
    except (OSError, ValueError) as err:
        raise VolVizError(f"cannot map the file ({err})", path=path) from None
    return [to_volume(array, placement.affine(), path=path, field_name=name, nonfinite=nonfinite)]
