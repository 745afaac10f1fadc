"""Image stacks: a multi-page TIFF (tifffile) or numbered PNG slices (Pillow).

Axes: column c of an image is x (i = c); row r is y counted upwards from the
bottom row (j = ny - 1 - r), so that image row 0, the top of the picture,
is the top of the volume and a slice looks upright when viewed from +z with
+y up; page or slice number n is z (k = n, in file or numeric order).

Values: greyscale images are read as they are (8/16/32-bit integers,
32-bit float). RGB is converted to luminance with the ITU-R BT.601 weights
``0.299 R + 0.587 G + 0.114 B`` (those of Pillow's ``convert("L")``),
computed in float64 without rounding; an alpha channel is not used.

Placement: none is read from the files (TIFF resolution tags and ImageJ
spacing are not used): voxel size and origin come from ``placement``
(default 1 and 0).
"""

from __future__ import annotations

import logging
import re
from contextlib import contextmanager
from itertools import pairwise
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .common import FROM_FILE, Placement, check_allocation, check_dtype, to_volume

# ITU-R BT.601 luma weights of R, G, B.
LUMA_WEIGHTS = (0.299, 0.587, 0.114)
# Pillow modes read as one value per pixel, and the colour ones turned into luminance.
GREY_MODES = ("L", "I;16", "I;16L", "I;16B", "I", "F")
COLOUR_MODES = ("RGB",)
# A numbered slice: everything up to the last run of digits before ".png", that run, the suffix.
NUMBERED_PNG = re.compile(r"^(?P<prefix>.*?)(?P<number>\d+)(?P<suffix>\.png)$", re.IGNORECASE)


def _luminance(rgb: np.ndarray) -> np.ndarray:
    """(..., 3 or more) colour samples to (...) luminance, computed in float64 and stored as the
    float32 the Volume holds (extra samples, e.g. alpha, unused)."""
    return (rgb[..., :3].astype(np.float64) @ np.asarray(LUMA_WEIGHTS)).astype(np.float32)


def _slices_to_volume_order(stack: np.ndarray) -> np.ndarray:
    """(nz, ny, nx) pages of rows of columns to [i, j, k] = x, y, z with row 0 at the top (j = ny - 1)."""
    return stack.transpose(2, 1, 0)[:, ::-1, :]


class _LogRecords(logging.Handler):
    def __init__(self, level: int):
        super().__init__(level)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextmanager
def _tifffile_errors():
    """tifffile's ERROR log records while reading: the library's word that "the returned image data may
    be wrong or incomplete" (a page offset past the end of a truncated file, zero-filled segments)."""
    handler = _LogRecords(logging.ERROR)
    logger = logging.getLogger("tifffile")
    logger.addHandler(handler)
    try:
        yield handler.messages
    finally:
        logger.removeHandler(handler)


def read_tiff(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
) -> list:
    """One Volume from a TIFF holding one 3D stack (a multi-page file or one 3D series).

    Pages are z, rows y (flipped, see the module docstring), columns x.
    """
    import tifffile

    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    name = field_name or path.stem
    with _tifffile_errors() as errors:
        try:
            tif = tifffile.TiffFile(path)
        except (tifffile.TiffFileError, ValueError, OSError) as err:
            raise VolVizError(f"cannot read as TIFF ({err})", path=path) from None
        with tif:
            # Index every page first: a truncated chain of pages shows up here, as an ERROR record.
            len(tif.pages)
            series = tif.series
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=path)
            if len(series) != 1:
                shapes = ", ".join(str(s.shape) for s in series)
                raise VolVizError(f"holds {len(series)} image series ({shapes}); expected one 3D stack", path=path)
            series = series[0]
            axes, shape = series.axes, tuple(int(n) for n in series.shape)
            # Colour samples (chunky YXS or planar SYX) are one axis, "S", folded into luminance below.
            colour = series.keyframe.photometric == tifffile.PHOTOMETRIC.RGB and "S" in axes
            stack_shape = tuple(n for axis, n in zip(axes, shape, strict=True) if not (colour and axis == "S"))
            if len(stack_shape) == 2:
                raise VolVizError(f"is a single 2D image {shape} (axes {axes}), not a stack of pages", path=path)
            if len(stack_shape) != 3:
                raise VolVizError(f"expected one 3D stack, got shape {shape} (axes {axes})", path=path, element=name)
            check_allocation(stack_shape[::-1], path, name)
            check_dtype(series.dtype, path, name)
            try:
                stack = series.asarray()
            except (ValueError, OSError, EOFError) as err:
                raise VolVizError(f"truncated or unreadable pixel data ({err})", path=path, element=name) from None
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=path, element=name)
    if colour:
        stack = _luminance(np.moveaxis(stack, axes.index("S"), -1))
    return [
        to_volume(_slices_to_volume_order(stack), placement.affine(), path=path, field_name=name, nonfinite=nonfinite)
    ]


def _numbered_slices(path: Path) -> tuple[list[Path], str]:
    """The numbered slice files of the set that ``path`` (a slice or a directory) belongs to,
    in numeric order, and the set's prefix."""
    if path.is_dir():
        matches = [(f, NUMBERED_PNG.match(f.name)) for f in path.iterdir() if f.is_file()]
        matches = [(f, m) for f, m in matches if m]
        prefixes = sorted({f"{m['prefix']}<n>{m['suffix']}" for _, m in matches})
        if not matches:
            raise VolVizError("holds no numbered .png slices (named like slice_000.png, slice_001.png, ...)", path=path)
        if len(prefixes) > 1:
            raise VolVizError(
                f"holds several numbered .png sets ({', '.join(prefixes)}); give one slice of the set to read",
                path=path,
            )
    else:
        if not path.is_file():
            raise VolVizError("file not found", path=path)
        match = NUMBERED_PNG.match(path.name)
        if not match:
            raise VolVizError(
                "is a single image, not a numbered slice stack (name the slices like slice_000.png, "
                "slice_001.png, ...)",
                path=path,
            )
        matches = [(f, NUMBERED_PNG.match(f.name)) for f in path.parent.iterdir() if f.is_file()]
        matches = [
            (f, m)
            for f, m in matches
            if m and m["prefix"] == match["prefix"] and m["suffix"].lower() == match["suffix"].lower()
        ]
    numbered = sorted((int(m["number"]), f) for f, m in matches)
    step = numbered[1][0] - numbered[0][0] if len(numbered) > 1 else 1
    for (before, previous), (number, file) in pairwise(numbered):
        if number == before:
            raise VolVizError(
                f"{previous.name} and {file.name} have the same slice number {number}", path=path, element=file.name
            )
        if number - before != step:
            raise VolVizError(
                f"slice numbers go in steps of {step} but jump from {before} to {number} at "
                f"{file.name} (a missing slice?)",
                path=path,
                element=file.name,
            )
    return [f for _, f in numbered], matches[0][1]["prefix"]


def _open_image(file: Path, path: Path):
    from PIL import Image, UnidentifiedImageError

    try:
        return Image.open(file)
    except Image.DecompressionBombError as err:
        raise VolVizError(f"refused by Pillow as too large ({err})", path=path, element=file.name) from None
    except (UnidentifiedImageError, OSError, ValueError) as err:
        raise VolVizError(f"cannot read as an image ({err})", path=path, element=file.name) from None


def read_png_stack(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
) -> list:
    """One Volume from numbered PNG slices, given any one of them or their directory.

    Siblings with the same prefix and suffix (``slice_000.png``,
    ``slice_001.png``, ...) are stacked in numeric order (2 before 10) as z;
    all must have one size and one mode (greyscale L, I;16, I, F, or RGB).
    The field is named after the prefix (``slice``), else the directory.
    """
    path = Path(path)
    files, prefix = _numbered_slices(path)
    folder = path if path.is_dir() else path.parent
    name = field_name or prefix.rstrip("_-. ") or folder.name
    first = None
    for file in files:
        with _open_image(file, path) as image:
            size, mode = image.size, image.mode
        if mode not in GREY_MODES + COLOUR_MODES:
            raise VolVizError(
                f"image mode {mode} is not supported (greyscale {', '.join(GREY_MODES)} or "
                f"colour {', '.join(COLOUR_MODES)})",
                path=path,
                element=file.name,
            )
        if first is None:
            first = (file, size, mode)
        elif (size, mode) != first[1:]:
            raise VolVizError(
                f"is {size[0]}x{size[1]} pixels mode {mode}, but the first slice {first[0].name} is "
                f"{first[1][0]}x{first[1][1]} mode {first[2]}",
                path=path,
                element=file.name,
            )
    (width, height), mode = first[1], first[2]
    check_allocation((width, height, len(files)), path, name)
    slices = []
    for file in files:
        with _open_image(file, path) as image:
            try:
                pixels = np.asarray(image)
            except (OSError, ValueError, SyntaxError) as err:
                raise VolVizError(f"truncated or unreadable pixels ({err})", path=path, element=file.name) from None
        check_dtype(pixels.dtype, path, file.name)
        slices.append(_luminance(pixels) if mode in COLOUR_MODES else pixels)
    stack = np.stack(slices)
    return [
        to_volume(_slices_to_volume_order(stack), placement.affine(), path=path, field_name=name, nonfinite=nonfinite)
    ]
