"""Readers that turn grid files into Volumes.

Only NumPy ``.npy`` lands with the foundation; the other formats (VDB, NRRD,
NIfTI, TIFF, DICOM, VTK image data) join ``READERS`` with their issue.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import VolVizError
from .volume import Volume, affine_from_voxel_size, first_nonfinite_index

# Largest magnitude a float32 holds; float64 input beyond it would become Inf.
FLOAT32_MAX = float(np.finfo(np.float32).max)


def read_npy(path, *, voxel_size=1.0, origin=(0.0, 0.0, 0.0), field_name: str | None = None) -> Volume:
    """Read a 3D ``.npy`` array as a Volume.

    The array is taken as indexed [i, j, k] = x, y, z. It is memory-mapped,
    never unpickled (object arrays are refused). Integer and float dtypes are
    converted to float32; values outside float32's range or non-finite values
    are rejected with the voxel that holds them.

    voxel_size : float or (3,), world units per voxel
    origin : (3,), world position of voxel (0, 0, 0)
    """
    path = Path(path)
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except FileNotFoundError:
        raise VolVizError("file not found", path=path) from None
    except ValueError as err:
        raise VolVizError(f"not a plain numeric .npy array ({err})", path=path) from None
    except OSError as err:
        raise VolVizError(f"cannot read as .npy ({err})", path=path) from None
    name = field_name or path.stem
    if array.ndim != 3:
        raise VolVizError(f"expected a 3D array, got shape {array.shape}", path=path, element=name)
    if not (
        np.issubdtype(array.dtype, np.integer) or np.issubdtype(array.dtype, np.floating) or array.dtype == np.bool_
    ):
        raise VolVizError(f"unsupported dtype {array.dtype}", path=path, element=name)
    if np.issubdtype(array.dtype, np.floating):
        bad = first_nonfinite_index(array)
        if bad is not None:
            raise VolVizError(f"value {array[bad]} at voxel {bad} is not finite", path=path, element=name)
        too_big = np.abs(array) > FLOAT32_MAX
        if too_big.any():
            where = tuple(int(v) for v in np.argwhere(too_big)[0])
            raise VolVizError(f"value {array[where]} at voxel {where} exceeds float32 range", path=path, element=name)
    try:
        affine = affine_from_voxel_size(voxel_size, origin)
    except VolVizError as err:
        raise VolVizError(err.reason, path=path, element=err.element) from None
    return Volume(np.asarray(array, dtype=np.float32), affine, field_name=name)


READERS = {".npy": read_npy}


def read_grid(path, **options) -> Volume:
    """Read any supported grid file, chosen by its extension."""
    path = Path(path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise VolVizError(
            f"unsupported grid format {path.suffix!r} (supported: {', '.join(sorted(READERS))})", path=path
        )
    return reader(path, **options)
