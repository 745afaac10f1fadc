"""MRC / CCP4 maps (cryo-EM, crystallography) through the ``mrcfile`` package.

Axes: the file stores sections of rows of columns; MAPC, MAPR and MAPS say which of
x, y, z (1, 2, 3) the columns, rows and sections run along (1, 2, 3 in most maps), so
voxel [i, j, k] = x, y, z is found through that permutation.

Placement: the voxel size in angstroms (the header's cell lengths over its sampling,
``mrcfile``'s ``voxel_size``), the map's start indices (NXSTART, NYSTART, NZSTART, along
the columns, rows and sections) times it, plus the header's ORIGIN (angstroms, MRC2014),
placed in metres (1 angstrom = 1e-10 m; ``placement`` overrides as for every reader).

Validation: the header is read first (``header_only``) and checked by ``mrcfile`` itself
(``permissive=False``: a wrong map ID, mode or size is refused); the sizes are checked
against the memory before the voxels are mapped; a file shorter than its header says is
refused by ``mrcfile``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import placed_volume
from .input_checks import check_allocation, check_dtype
from .placement import FROM_FILE, Placement

ANGSTROM = "angstrom"


def _header(path: Path):
    import mrcfile

    try:
        with mrcfile.open(path, mode="r", header_only=True, permissive=False) as mrc:
            return mrc.header.copy(), mrc.voxel_size.copy()
    except (ValueError, OSError, EOFError) as err:
        raise VolVizError(f"not a readable MRC/CCP4 map ({err})", path=path, element="header") from None


def _stored_dtype(header):
    """The map's values' dtype by its MODE (memory-mapped: the float32 copy and its
    temporaries are what the read allocates); None for a mode mrcfile does not know (the
    read refuses it)."""
    import mrcfile

    try:
        return mrcfile.utils.data_dtype_from_header(header)
    except ValueError:
        return None


def _check_file_size(path: Path, header, counts) -> None:
    """An MRC file holds its 1024-byte header, its extended header (NSYMBT bytes) and the
    voxels its NX, NY, NZ and MODE describe, and nothing more: mrcfile reads a longer file's
    first voxels (a header claiming fewer, or a smaller type, than the data holds). A shorter
    one mrcfile refuses itself."""
    dtype = _stored_dtype(header)
    if dtype is None:
        return
    extended = int(header.nsymbt)
    expected = 1024 + extended + int(np.prod(counts, dtype=object)) * np.dtype(dtype).itemsize
    size = path.stat().st_size
    if size > expected:
        raise VolVizError(
            f"holds {size} bytes, but its header says {expected} (1024 + {extended} of extended header + "
            f"{counts[0]} x {counts[1]} x {counts[2]} voxels of {np.dtype(dtype).name}): its NX, NY, NZ or MODE lie",
            path=path,
            element="header",
        )


def read_mrc(path, *, placement: Placement = FROM_FILE, field_name: str | None = None, nonfinite: str = "refuse"):
    """One Volume from an MRC or CCP4 map (``.mrc``, ``.map``, ``.ccp4``, ``.mrcs``)."""
    import mrcfile

    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    name = field_name or path.stem
    header, voxel = _header(path)
    counts = (int(header.nx), int(header.ny), int(header.nz))  # columns, rows, sections
    axes = (int(header.mapc), int(header.mapr), int(header.maps))
    if sorted(axes) != [1, 2, 3]:
        raise VolVizError(f"MAPC, MAPR, MAPS must be 1, 2, 3 in some order, got {axes}", path=path, element="header")
    size = [0, 0, 0]
    for file_axis, world_axis in enumerate(axes):
        size[world_axis - 1] = counts[file_axis]
    check_allocation(size, path, name, dtype=_stored_dtype(header))
    _check_file_size(path, header, counts)
    try:
        with mrcfile.mmap(path, mode="r", permissive=False) as mrc:
            check_dtype(mrc.data.dtype, path, name)
            data = np.asarray(mrc.data)
            if data.ndim == 2:
                data = data[None]
            # data[section, row, column]: move each file axis to its x, y, z place.
            order = [0, 0, 0]
            for file_axis, world_axis in enumerate(axes):
                order[world_axis - 1] = 2 - file_axis  # column = last array axis
            volume_data = np.array(data.transpose(order), dtype=np.float32)
    except (ValueError, OSError, EOFError) as err:
        raise VolVizError(f"truncated or unreadable map ({err})", path=path, element=name) from None
    spacing = np.array([float(voxel.x), float(voxel.y), float(voxel.z)])
    if not np.all(np.isfinite(spacing)) or np.any(spacing <= 0):
        spacing = np.ones(3)  # a header without a cell: voxel units, as mrcfile reports 0
    start = np.zeros(3)
    for file_axis, world_axis in enumerate(axes):
        start[world_axis - 1] = float((header.nxstart, header.nystart, header.nzstart)[file_axis])
    origin = np.array([float(header.origin.x), float(header.origin.y), float(header.origin.z)])
    affine = np.diag([*spacing, 1.0])
    affine[:3, 3] = origin + start * spacing
    return [placed_volume(volume_data, placement, affine, ANGSTROM, path=path, field_name=name, nonfinite=nonfinite)]
