"""NumPy ``.npy`` and ``.npz`` grids (never unpickled, memory-mapped)."""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import to_volume, vector_volume
from .input_checks import check_allocation, check_dtype
from .placement import FROM_FILE, Placement


def _open_npy(path: Path):
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except FileNotFoundError:
        raise VolVizError("file not found", path=path) from None
    except ValueError as err:
        raise VolVizError(f"not a plain numeric .npy array ({err})", path=path) from None
    except (OSError, EOFError) as err:  # EOFError: an empty or cut header
        raise VolVizError(f"cannot read as .npy ({err or 'no data'})", path=path) from None
    check_exact_length(path, getattr(array, "offset", 0) + array.nbytes, "array data")
    return array


def check_exact_length(path: Path, expected: int, element: str) -> None:
    """Refuse a file longer than its header says (bytes after the data are not VolViz's to
    guess at); a shorter one the memory map refuses already."""
    size = path.stat().st_size
    if size > expected:
        raise VolVizError(
            f"{size - expected} bytes follow the {expected} its header describes: not as numpy writes a "
            ".npy, refused (a damaged or appended file)",
            path=path,
            element=element,
        )


def read_npy(
    path, *, placement: Placement = FROM_FILE, field_name: str | None = None, nonfinite: str = "refuse"
) -> list:
    """One Volume from a 3D ``.npy`` array indexed [i, j, k] = x, y, z, or from an
    (nx, ny, nz, 3) array of vectors: their magnitude, ``NAME_magnitude``, carrying the vector
    (``Volume.vector``, components in world axes).

    The file carries no placement: voxel size and origin come from
    ``placement`` (default 1 and 0).
    """
    path = Path(path)
    array = _open_npy(path)
    name = field_name or path.stem
    check_dtype(array.dtype, path, name)
    return [_volume_of(array, placement, path, name, nonfinite, required=True)]


def _is_vectors(array) -> bool:
    return array.ndim == 4 and array.shape[3] == 3


def _volume_of(array, placement, path: Path, name: str, nonfinite: str, required: bool):
    """A 3D array's Volume, or a vector array's magnitude; None for another rank unless ``required``."""
    if _is_vectors(array):
        check_allocation(array.shape[:3], path, name, dtype=array.dtype, components=3)
        vector_name = name.removesuffix("_magnitude")
        return vector_volume(array, placement.affine(), path=path, field_name=vector_name, nonfinite=nonfinite)
    if array.ndim != 3:
        if not required:
            return None
        raise VolVizError(
            f"expected a 3D array (or (nx, ny, nz, 3) vectors), got shape {array.shape}", path=path, element=name
        )
    check_allocation(array.shape, path, name, dtype=array.dtype)
    return to_volume(array, placement.affine(), path=path, field_name=name, nonfinite=nonfinite)


def read_npz(
    path, *, placement: Placement = FROM_FILE, field_name: str | None = None, nonfinite: str = "refuse"
) -> list:
    """Every 3D array of a ``.npz`` archive as a Volume named after its key, and every
    (nx, ny, nz, 3) one as its magnitude carrying the vector (as ``read_npy``), or only
    ``field_name``. Arrays of other ranks are skipped; an archive without one is an error."""
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    try:
        archive = np.load(path, allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile) as err:
        raise VolVizError(f"cannot read as .npz ({err})", path=path) from None
    volumes = []
    with archive:
        keys = [field_name] if field_name else list(archive.files)
        for key in keys:
            if key not in archive.files:
                raise VolVizError(f"no array named {key!r} (has {', '.join(archive.files)})", path=path)
            try:
                array = archive[key]
            except ValueError as err:
                raise VolVizError(f"not a plain numeric array ({err})", path=path, element=key) from None
            except (zipfile.BadZipFile, EOFError, OSError, zlib.error) as err:  # a damaged member
                raise VolVizError(f"damaged archive member ({err})", path=path, element=key) from None
            volume = _volume_of(array, placement, path, key, nonfinite, required=bool(field_name))
            if volume is not None:
                volumes.append(volume)
    if not volumes:
        raise VolVizError("holds no 3D array (nor (nx, ny, nz, 3) vectors)", path=path)
    return volumes
