"""What every grid reader shares: allocation limits, dtype conversion, and
the handling of non-finite values, each failing with the file, the element
and the reason.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from ..errors import VolVizError
from ..memory_budget import check_fits
from ..volume import Volume, affine_from_voxel_size, first_nonfinite_index

# Largest magnitude a float32 holds; larger finite input would become Inf.
FLOAT32_MAX = float(np.finfo(np.float32).max)
# Hard cap on voxels per grid (8 Gi voxels = 32 GiB as float32), checked
# against the header before anything is allocated or read.
MAX_VOXELS = 1 << 33
NONFINITE_POLICIES = ("refuse", "mask")
# Integer and float dtypes VolViz converts to float32 (bool as 0/1).
SUPPORTED_KINDS = "biuf"


# Metres per length unit, by the names files use for them (NIfTI xyzt_units as nibabel
# spells them, NRRD "space units", DICOM's millimetres, OME-NGFF's UDUNITS names); fmt: skip
# keeps five to a line.
LENGTH_UNITS = {
    "m": 1.0, "meter": 1.0, "metre": 1.0, "meters": 1.0, "metres": 1.0,
    "km": 1e3, "kilometer": 1e3, "dm": 1e-1, "decimeter": 1e-1, "centimeter": 1e-2,
    "cm": 1e-2, "mm": 1e-3, "millimeter": 1e-3, "millimetre": 1e-3, "inch": 0.0254, "foot": 0.3048,
    "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "micron": 1e-6, "microns": 1e-6, "micrometer": 1e-6, "micrometre": 1e-6,
    "nm": 1e-9, "nanometer": 1e-9, "angstrom": 1e-10, "a": 1e-10, "å": 1e-10, "pm": 1e-12, "picometer": 1e-12,
}  # fmt: skip


def length_unit_scale(unit: str, path=None) -> float:
    """Metres per ``unit`` (a name in LENGTH_UNITS; "" or "unknown": 1, the file's numbers as metres)."""
    name = (unit or "").strip().lower()
    if name in ("", "unknown", "none"):
        return 1.0
    if name not in LENGTH_UNITS:
        raise VolVizError(
            f"unknown length unit {unit!r} (known: {', '.join(sorted(set(LENGTH_UNITS)))}; or give a scale)",
            path=path,
            element="units",
        )
    return LENGTH_UNITS[name]


@dataclass(frozen=True)
class Placement:
    """Where the user wants the grid, overriding what the file says.

    voxel_size : float or (3,) world units (metres) per voxel, or None (the file's, else 1)
    origin : (3,) world position of voxel (0, 0, 0), or None (the file's, else 0)
    scale : metres per length unit of the file's placement, or None: from the unit the file
        states (millimetres: 0.001), 1 where it states none. A voxel size and origin given
        here are metres already and are not scaled.
    """

    voxel_size: object = None
    origin: object = None
    scale: float | None = None

    def world_scale(self, unit: str = "", path=None) -> float:
        """The factor from the file's lengths (in ``unit``) to world metres."""
        if self.scale is not None:
            if not (np.isfinite(self.scale) and self.scale > 0):
                raise VolVizError(f"scale must be finite and > 0, got {self.scale}", path=path, element="scale")
            return float(self.scale)
        return length_unit_scale(unit, path)

    def affine(self, file_affine: np.ndarray | None = None, unit: str = "", path=None) -> np.ndarray:
        """The index-to-world affine in metres: the file's (in ``unit``) scaled, then the
        voxel size and origin given here."""
        if file_affine is None:
            file_affine = np.eye(4)
        affine = np.array(file_affine, dtype=np.float64)
        affine[:3, :] *= self.world_scale(unit, path)
        if self.voxel_size is not None:
            size = affine_from_voxel_size(self.voxel_size)
            directions = affine[:3, :3] / np.linalg.norm(affine[:3, :3], axis=0)
            affine[:3, :3] = directions @ size[:3, :3]
        if self.origin is not None:
            affine[:3, 3] = np.asarray(self.origin, dtype=np.float64)
        return affine


# The default: everything from the file.
FROM_FILE = Placement()


def read_peak_bytes(dtype=None, *, compressed: bool = False, scaled: bool = False, components: int = 1) -> int:
    """Bytes a voxel a read peaks at: the file's values (``components`` of ``dtype`` each;
    float64 when the reader scales them, as nibabel's slope and DICOM's rescale do), once
    more when they come out of a compressed stream (the decompressed buffer and the array
    made of it), and the float64 temporaries, the float32 volume and its mask; with several
    components, the float64 sum of squares and one component that make their magnitude (or
    luminance). Measured with tracemalloc and the peak resident size
    (tests/cli/test_memory_refusal.py): float64 .nii.gz 25, a gzip NRRD 31, scaled .nii.gz 25,
    uint8 .nii 8, float64 .vti 26, RGB TIFF 35 bytes a voxel; this bound is at or above
    each. Without a dtype: the float32 volume alone (4)."""
    if dtype is None:
        return 4
    components = max(1, int(components))
    values = (8 if scaled else np.dtype(dtype).itemsize) * components
    return (3 if compressed else 2) * values + 13 + (16 if components > 1 else 0)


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


def placed_volume(array, placement: Placement, file_affine, unit: str, *, path, **volume_options) -> Volume:
    """``to_volume`` placed by ``placement`` from the file's own affine (None: none) in its
    length ``unit``: the affine in metres, and the unit and factor it was read with."""
    return to_volume(
        array,
        placement.affine(file_affine, unit, path),
        path=path,
        length_unit=unit,
        world_scale=placement.world_scale(unit, path),
        **volume_options,
    )


def slices_to_volume_order(stack: np.ndarray) -> np.ndarray:
    """(nz, ny, nx) pages of rows of columns to [i, j, k] = x, y, z with row 0 at the top (j = ny - 1)."""
    return stack.transpose(2, 1, 0)[:, ::-1, :]


def channel_volumes(
    stack, names, placement: Placement, file_affine, unit: str, *, path, colors=None, **volume_options
) -> list:
    """One placed Volume per channel of a (c, nz, ny, nx) stack (a microscope's pages of rows),
    named by ``names``; a single channel is a field of its own (channel -1). ``colors``: each
    channel's display colour (linear RGB 0..1, or None) where the file gives them; a single
    channel keeps none (its TF is the preset's, as any field's)."""
    channels = len(stack)
    colors = list(colors or []) + [None] * channels
    return [
        placed_volume(
            slices_to_volume_order(stack[c]),
            placement,
            file_affine,
            unit,
            path=path,
            field_name=names[c],
            channel=c if channels > 1 else -1,
            channel_color=colors[c] if channels > 1 else None,
            **volume_options,
        )
        for c in range(channels)
    ]


def srgb_channel_color(rgb) -> tuple[float, float, float] | None:
    """A channel's display colour as a file gives it, 8-bit sRGB (R, G, B in 0..255), as the
    linear RGB in 0..1 that ``Volume.channel_color`` holds; None for white, which says no
    colour (OME's default Color -1, ImageJ's Grays LUT): such a channel's TF is the preset's."""
    from ..color_space import srgb_to_linear

    rgb = np.asarray(rgb, dtype=np.float64)
    if np.all(rgb >= 255.0):
        return None
    return tuple(float(c) for c in srgb_to_linear(rgb / 255.0))


def to_volume(
    array,
    affine,
    *,
    path,
    field_name: str,
    nonfinite: str = "refuse",
    units: str = "",
    length_unit: str = "",
    world_scale: float = 1.0,
    time_step: int = 0,
    time_steps: int = 1,
    labels: bool = False,
    channel: int = -1,
    channel_color=None,
    placement_note: str = "",
) -> Volume:
    """A float32 Volume from any numeric array of shape (nx, ny, nz) (step ``time_step`` of
    the ``time_steps`` a 4D file holds).

    nonfinite : 'refuse' raises on the first NaN/Inf, naming its voxel;
    'mask' sets them to 0 and leaves them out of ``Volume.active`` (the
    count is ``Volume.masked_voxels``).
    """
    if nonfinite not in NONFINITE_POLICIES:
        raise VolVizError(f"nonfinite must be one of {NONFINITE_POLICIES}, got {nonfinite!r}", path=path)
    array = np.asarray(array)
    source_dtype = array.dtype
    check_dtype(array.dtype, path, field_name)
    if array.ndim != 3:
        raise VolVizError(f"expected a 3D array, got shape {array.shape}", path=path, element=field_name)
    active = None
    if array.dtype.kind == "f":
        finite = np.isfinite(array)
        if not finite.all():
            if nonfinite == "refuse":
                bad = first_nonfinite_index(array)
                raise VolVizError(
                    f"value {array[bad]} at voxel {bad} is not finite (use nonfinite='mask' to "
                    f"mask the {int((~finite).sum())} such voxels)",
                    path=path,
                    element=field_name,
                )
            array = np.where(finite, array, 0)
            active = finite
        # Only types wider than float32 can hold values beyond its range (float16 cannot).
        too_big = (
            np.abs(np.where(np.isfinite(array), array, 0)) > FLOAT32_MAX
            if array.dtype.itemsize > 4
            else np.zeros(array.shape, dtype=bool)
        )
        if too_big.any():
            where = tuple(int(v) for v in np.argwhere(too_big)[0])
            raise VolVizError(
                f"value {array[where]} at voxel {where} exceeds float32 range", path=path, element=field_name
            )
    try:
        return Volume(
            np.asarray(array, dtype=np.float32),
            affine,
            field_name=field_name,
            units=units,
            active=active,
            source_dtype=str(source_dtype),
            length_unit=length_unit,
            world_scale=world_scale,
            time_step=time_step,
            time_steps=time_steps,
            labels=labels,
            channel=channel,
            channel_color=None if channel_color is None else tuple(float(c) for c in channel_color),
            placement_note=placement_note,
        )
    except VolVizError as err:
        raise VolVizError(err.reason, path=path, element=field_name) from None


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
