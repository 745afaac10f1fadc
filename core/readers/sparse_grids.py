"""Grids larger than memory read as their stored bricks (``SparseVolume``), a layer at a time.

A 2048^3 float32 grid is 32 GiB, past this machine's memory as a dense array; a cloud, a
vessel tree or a segmented organ fills a few per cent of it. A file whose voxels can be
memory-mapped (NumPy ``.npy``; raw; NRRD with raw encoding, attached or detached) is read a
layer of bricks (BRICK + 1 planes along x) at a time through the map, converted to float32,
and only the bricks holding a voxel other than the background are kept
(``sparse_volume.collect_bricks``, which also refuses a voxel that is not finite, naming it).
What it holds is one layer and the kept bricks: refused, naming the numbers, as soon as the
kept bricks pass the budget (a field that fills its box is no cloud: read it at a coarser
level, or crop it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import MemoryLimit, VolVizError
from ..sparse_volume import BRICK, STORED, SparseVolume, brick_grid, collect_bricks, slab_shape
from .input_checks import check_dtype
from .placement import FROM_FILE, Placement

MAPPED_FORMATS = ("npy", "raw", "nrrd")
BRICK_BYTES = 4 * STORED**3


@dataclass
class MappedGrid:
    """A grid file's voxels as a read-only map, indexed [i, j, k] = x, y, z, and its placement."""

    array: np.ndarray
    affine: np.ndarray
    field_name: str
    path: Path
    units: str = ""


def map_npy(path: Path, placement: Placement = FROM_FILE, field_name: str | None = None) -> MappedGrid:
    from .numpy_files import _open_npy

    array = _open_npy(path)
    if array.ndim != 3:
        raise VolVizError(f"expected a 3D array to read as bricks, got shape {array.shape}", path=path)
    check_dtype(array.dtype, path, field_name or path.stem)
    return MappedGrid(array, placement.affine(), field_name or path.stem, path)


def map_raw(path: Path, placement: Placement = FROM_FILE, field_name: str | None = None, *, shape=None, dtype=None,
            byte_order: str = "little", header_bytes: int = 0, order: str = "x-fastest") -> MappedGrid:  # fmt: skip
    from .raw_files import _layout

    shape, dtype, header_bytes, numpy_order = _layout(path, shape, dtype, byte_order, header_bytes, order)
    need = header_bytes + math.prod(shape) * dtype.itemsize
    if path.stat().st_size != need:
        raise VolVizError(f"the file has {path.stat().st_size} bytes, its layout makes {need}", path=path)
    array = np.memmap(path, dtype=dtype, mode="r", offset=header_bytes, shape=shape, order=numpy_order)
    return MappedGrid(array, placement.affine(), field_name or path.stem, path)


def map_nrrd(path: Path, placement: Placement = FROM_FILE, field_name: str | None = None) -> MappedGrid:
    import nrrd

    from .input_checks import data_file_beside
    from .nrrd_files import _check_data_size, _file_affine, _read_header, _space_unit

    with open(path, "rb") as fh:
        header = _read_header(path, fh)
        sizes = tuple(int(n) for n in header.get("sizes", ()))
        if header.get("dimension") != 3 or len(sizes) != 3:
            raise VolVizError(f"expected 3D data to read as bricks, the header gives sizes {sizes}", path=path)
        if str(header.get("encoding", "raw")).lower() != "raw":
            raise VolVizError(
                f"{header.get('encoding')} data cannot be read a layer at a time (only raw encoding maps): "
                "recompress it as raw, or read a coarser level",
                path=path,
                element="encoding",
            )
        dtype = nrrd.reader._determine_datatype(header)
        check_dtype(dtype, path, field_name or path.stem)
        _check_data_size(path, header, fh, dtype)
        data_file = header.get("datafile", header.get("data file"))
        start = fh.tell() if data_file is None else 0
    data_path = path if data_file is None else data_file_beside(path, data_file)
    start += int(header.get("byteskip", header.get("byte skip", 0)))
    array = np.memmap(data_path, dtype=dtype, mode="r", offset=start, shape=sizes, order="F")
    unit = _space_unit(header, path)
    return MappedGrid(array, placement.affine(_file_affine(header, path), unit, path), field_name or path.stem, path)


MAPPERS = {"npy": map_npy, "raw": map_raw, "nrrd": map_nrrd}


def sparse_steps(grid: MappedGrid, budget: int, background: float = 0.0):
    """Steps (layers of bricks read, layers); returns the grid's SparseVolume. Refused as soon
    as the kept bricks pass ``budget`` bytes."""
    shape = tuple(int(n) for n in grid.array.shape)
    layers = brick_grid(shape)[0]
    slab = np.empty(slab_shape(shape), dtype=np.float32)
    nx, ny, nz = shape

    def pieces():
        for bx in range(layers):
            first = BRICK * bx
            planes = min(STORED, nx - first)
            slab.fill(np.float32(background))
            # float32 through the map; past the box the background (a clamped sample never weighs it)
            slab[:planes, :ny, :nz] = grid.array[first : first + planes]
            yield bx, 0, 0, slab

    steps = collect_bricks(pieces(), background)
    while True:
        try:
            done, kept = next(steps)
        except StopIteration as finished:
            coords, bricks = finished.value
            break
        except VolVizError as err:  # a voxel that is not finite, named by its index
            raise VolVizError(err.reason, path=grid.path, element=grid.field_name) from None
        if kept * BRICK_BYTES > budget:
            total = math.prod(brick_grid(shape))
            raise MemoryLimit(
                f"{grid.field_name}: {kept:,} of the {total:,} bricks of the first {done} of {layers} layers hold "
                f"values other than {background:g}, past the budget of {budget / 2**30:.2f} GiB as bricks: the "
                "field fills its box (no cloud to keep as bricks); read a coarser level or crop it",
                path=grid.path,
                element=grid.field_name,
            )
        yield done, layers
    return SparseVolume(shape, grid.affine, coords, bricks, float(background), field_name=grid.field_name,
                        units=grid.units)  # fmt: skip
