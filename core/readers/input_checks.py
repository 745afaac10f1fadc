"""What a grid reader checks before it reads, each refusal naming the file, the element and
the reason: voxel counts and the memory a read peaks at, supported dtypes, a time step in
range, a regular file, a detached header's data file."""

from __future__ import annotations

import os

import numpy as np

from ..errors import VolVizError
from ..memory_budget import check_fits

# Hard cap on voxels per grid (8 Gi voxels = 32 GiB as float32), checked
# against the header before anything is allocated or read.
MAX_VOXELS = 1 << 33


# Integer and float dtypes VolViz converts to float32 (bool as 0/1).
SUPPORTED_KINDS = "biuf"


# A 3-component array is a vector, kept beside its magnitude (``arrays.vector_volume``): the
# float32 vector, the masked copy it is made from and the float64 magnitude.
VECTOR_KEPT_BYTES = 12 + 12 + 8


def read_peak_bytes(dtype=None, *, compressed: bool = False, scaled: bool = False, components: int = 1) -> int:
    """Bytes a voxel a read peaks at: the file's values (``components`` of ``dtype`` each;
    float64 when the reader scales them, as nibabel's slope and DICOM's rescale do), once
    more when they come out of a compressed stream (the decompressed buffer and the array
    made of it), and the float64 temporaries, the float32 volume and its mask; with several
    components, the float64 sum of squares and one component that make their magnitude (or
    luminance), and a vector's kept copy (``VECTOR_KEPT_BYTES``). Measured with tracemalloc and the peak resident size
    (tests/cli/test_memory_refusal.py): float64 .nii.gz 25, a gzip NRRD 31, scaled .nii.gz 25,
    uint8 .nii 8, float64 .vti 26, RGB TIFF 35 bytes a voxel; this bound is at or above
    each. Without a dtype: the float32 volume alone (4)."""
    if dtype is None:
        return 4
    components = max(1, int(components))
    values = (8 if scaled else np.dtype(dtype).itemsize) * components
    kept = VECTOR_KEPT_BYTES if components == 3 else 0
    return (3 if compressed else 2) * values + 13 + (16 if components > 1 else 0) + kept


def check_allocation(
    shape,
    path,
    element: str,
    bytes_per_voxel: int | None = None,
    *,
    dtype=None,
    compressed: bool = False,
    scaled: bool = False,
    components: int = 1,
) -> None:
    """Refuse a grid whose header asks for more than VolViz can hold, before allocating it:
    more voxels than MAX_VOXELS, or a read peaking (``read_peak_bytes`` of the file's
    ``dtype``, compression, scaling and components; or ``bytes_per_voxel`` given) past the
    memory available."""
    if bytes_per_voxel is None:
        bytes_per_voxel = read_peak_bytes(dtype, compressed=compressed, scaled=scaled, components=components)
    shape = tuple(int(n) for n in shape)
    if len(shape) != 3 or min(shape) < 1:
        raise VolVizError(f"expected 3 dimensions >= 1, got {shape}", path=path, element=element)
    voxels = int(np.prod(shape, dtype=object))
    if voxels > MAX_VOXELS:
        raise VolVizError(
            f"{shape} is {voxels:.3g} voxels, more than the limit of {MAX_VOXELS:.3g}", path=path, element=element
        )
    what = (
        f"{shape} as float32"
        if dtype is None
        else f"reading {shape} of {np.dtype(dtype)} ({bytes_per_voxel} bytes a voxel)"
    )
    check_fits(voxels * bytes_per_voxel, what, path=path, element=element)


def check_dtype(dtype, path, element: str) -> None:
    dtype = np.dtype(dtype)
    if dtype.kind not in SUPPORTED_KINDS or dtype.fields is not None:
        raise VolVizError(f"unsupported dtype {dtype} (integers, floats and bool are)", path=path, element=element)


def check_time_step(time_step, count: int, path, what: str = "time step") -> int:
    """``time_step`` as an index into ``count`` steps, or a VolVizError naming the range."""
    if isinstance(time_step, bool) or not isinstance(time_step, int | np.integer) or not 0 <= time_step < count:
        raise VolVizError(
            f"{what} {time_step!r} is out of range: the file holds {count} (0..{count - 1})",
            path=path,
            element="time step",
        )
    return int(time_step)


def check_regular_file(path, element: str = "file") -> None:
    """Refuse what is not a regular file (a FIFO, a device, a socket) before anything opens
    it: reading one would hang or never end (``/dev/zero``). Folders are left to the readers
    that take them (DICOM series, PNG stacks)."""
    import stat

    try:
        mode = os.stat(path).st_mode
    except OSError:
        return  # missing: the reader says "file not found"
    if stat.S_ISDIR(mode) or stat.S_ISREG(mode):
        return
    if stat.S_ISFIFO(mode):
        kind = "a named pipe (FIFO)"
    elif stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        kind = "a device"
    else:
        kind = "a socket or another special file"
    raise VolVizError(f"is {kind}, not a regular file: refused before reading", path=path, element=element)


def data_file_beside(header_path, name: str, element: str = "data file"):
    """The data file a detached header names, checked before it is opened: inside the
    header's folder or below it (after symbolic links: no ``/etc/passwd`` or ``../..``), and a
    regular file."""
    from pathlib import Path

    folder = Path(header_path).resolve().parent
    target = (folder / name).resolve()
    try:
        target.relative_to(folder)
    except ValueError:
        raise VolVizError(
            f"{element} {name!r} lies outside the folder of {Path(header_path).name} ({target}): refused",
            path=header_path,
            element=element,
        ) from None
    check_regular_file(target, element)
    return target
