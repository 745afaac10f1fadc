"""Image stacks: a multi-page TIFF (tifffile) or numbered PNG slices (Pillow).

Axes: column c of an image is x (i = c); row r is y counted upwards from the
bottom row (j = ny - 1 - r), so that image row 0, the top of the picture,
is the top of the volume and a slice looks upright when viewed from +z with
+y up; page or slice number n is z (k = n, in file or numeric order).

Values: greyscale images are read as they are (8/16/32-bit integers,
32-bit float). RGB is converted to luminance with the ITU-R BT.601 weights
``0.299 R + 0.587 G + 0.114 B`` (those of Pillow's ``convert("L")``),
computed in float64 without rounding; an alpha channel is not used.

Placement: an OME-TIFF's physical sizes (PhysicalSizeX/Y/Z and their units, micrometres
when none is named) or an ImageJ hyperstack's (the X/Y resolution tags and ``spacing``,
in its ``unit``) place the voxels, in metres; a plain TIFF or PNG slices state none: voxel
size 1 unless ``placement`` says. ``placement`` overrides the file as for every reader.
Channels (a C axis) become one Volume each; a T axis is time (``time_step``).
"""

from __future__ import annotations

import logging
import re
from contextlib import contextmanager
from itertools import pairwise
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .common import (
    FROM_FILE,
    Placement,
    channel_volumes,
    check_allocation,
    check_dtype,
    check_time_step,
    slices_to_volume_order,
    to_volume,
)

# ITU-R BT.601 luma weights of R, G, B.
LUMA_WEIGHTS = (0.299, 0.587, 0.114)
# Pillow modes read as one value per pixel, and the colour ones turned into luminance.
GREY_MODES = ("L", "I;16", "I;16L", "I;16B", "I", "F")
COLOUR_MODES = ("RGB",)
# What Pillow gives a slice of each mode as (colour slices become float32 luminance).
MODE_DTYPES = {"L": np.uint8, "I;16": np.uint16, "I;16L": np.uint16, "I;16B": np.uint16, "I": np.int32}
# A numbered slice: everything up to the last run of digits before ".png", that run, the suffix.
NUMBERED_PNG = re.compile(r"^(?P<prefix>.*?)(?P<number>\d+)(?P<suffix>\.png)$", re.IGNORECASE)


def _luminance(rgb: np.ndarray) -> np.ndarray:
    """(..., 3 or more) colour samples to (...) luminance, computed in float64 and stored as the
    float32 the Volume holds (extra samples, e.g. alpha, unused)."""
    return (rgb[..., :3].astype(np.float64) @ np.asarray(LUMA_WEIGHTS)).astype(np.float32)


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


def _require_capped_codecs(compression, path: Path, name: str) -> None:
    """Compressed TIFFs are decoded by imagecodecs, into a buffer of each strip's or tile's
    size: a stream that would inflate past it fails (tifffile's own zlib fallback inflates
    all of it first: a 500 kB strip to 512 MB for an 8 x 8 page). Without imagecodecs such a
    file is refused rather than read uncapped."""
    try:
        import imagecodecs  # noqa: F401
    except ImportError:
        raise VolVizError(
            f"is compressed ({getattr(compression, 'name', compression)}); reading it needs the imagecodecs "
            "package (pip install imagecodecs)",
            path=path,
            element=name,
        ) from None


# Axes a TIFF series may have besides one page axis (z): rows, columns, colour samples,
# channels and time (tifffile's names). Generic page axes ("I", "Q") are z.
PAGE_AXES = ("Z", "I", "Q")
HYPERSTACK_AXES = {"T", "C", "Y", "X", "S"}
OME_DEFAULT_UNIT = "µm"  # OME-XML's PhysicalSize unit when the file names none


def _ome_pixels(tif) -> dict:
    """The first image's Pixels element of an OME-TIFF's OME-XML (tifffile's xml2dict)."""
    import tifffile

    images = tifffile.xml2dict(tif.ome_metadata).get("OME", {}).get("Image", {})
    image = images[0] if isinstance(images, list) else images
    return image.get("Pixels", {}) or {}


def _unit_name(unit) -> str:
    """A unit as ImageJ or OME writes it ('micron', 'µm', 'μm', '\\u00B5m') in LENGTH_UNITS' spelling."""
    text = str(unit or "").strip()
    if text.lower().startswith("\\u00b5"):
        text = "µ" + text[6:]
    return text.replace("μ", "µ")  # Greek mu to the micro sign


def tiff_spacing(tif, path) -> tuple[tuple[float, float, float], str] | None:
    """((x, y, z) voxel size, its length unit) a microscopy TIFF states: OME-XML's
    PhysicalSizeX/Y/Z with their units, or ImageJ's X/Y resolution tags and ``spacing``
    with its ``unit``; None for a plain TIFF (which states no z spacing)."""
    from .common import length_unit_scale

    if tif.is_ome:
        pixels = _ome_pixels(tif)
        sizes, units = [], []
        for axis in "XYZ":
            value = pixels.get(f"PhysicalSize{axis}")
            sizes.append(1.0 if value is None else float(value))
            if value is not None:
                units.append(_unit_name(pixels.get(f"PhysicalSize{axis}Unit", OME_DEFAULT_UNIT)))
        if not units:
            return None
        scales = {length_unit_scale(unit, path) for unit in units}
        if len(scales) == 1:  # one unit for all (an axis without a size takes 1 of it): keep it
            return (sizes[0], sizes[1], sizes[2]), units[0]
        metres = [
            size * (length_unit_scale(_unit_name(pixels.get(f"PhysicalSize{axis}Unit", OME_DEFAULT_UNIT)), path))
            for axis, size in zip("XYZ", sizes, strict=True)
        ]
        return (metres[0], metres[1], metres[2]), "m"
    if tif.is_imagej:
        meta = tif.imagej_metadata or {}
        page = tif.pages[0]

        def per_pixel(tag: str) -> float:
            value = page.tags.get(tag)
            if value is None:
                return 1.0
            numerator, denominator = value.value
            return float(denominator) / float(numerator) if numerator else 1.0

        spacing = float(meta.get("spacing", 1.0) or 1.0)
        return (per_pixel("XResolution"), per_pixel("YResolution"), spacing), _unit_name(meta.get("unit", ""))
    return None


def _channel_names(tif, count: int, name: str) -> list[str]:
    """Field names of the channels: OME's channel names where it gives them, else name_c0, ..."""
    names = [f"{name}_c{k}" for k in range(count)]
    if tif.is_ome:
        channels = _ome_pixels(tif).get("Channel", [])
        channels = channels if isinstance(channels, list) else [channels]
        for k, channel in enumerate(channels[:count]):
            label = (channel or {}).get("Name") if isinstance(channel, dict) else None
            if label:
                names[k] = f"{name}_{label}"
    return names


def read_tiff(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
    time_step: int = 0,
) -> list:
    """Volumes from a TIFF holding one 3D stack: a multi-page file, an ImageJ hyperstack or an
    OME-TIFF. One Volume per channel (C axis; named by OME's channel names or _c0, _c1, ...),
    of time step ``time_step`` of a T axis; placed by the physical spacing OME-XML or ImageJ
    states (micrometres and the like, in metres), else voxel size 1.

    Pages are z, rows y (flipped, see the module docstring), columns x.
    """
    import tifffile

    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    name = field_name or path.stem.removesuffix(".ome")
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
            pages = [a for a in axes if a not in HYPERSTACK_AXES]
            if not pages and "Y" in axes and "X" in axes:
                raise VolVizError(f"is a single 2D image {shape} (axes {axes}), not a stack of pages", path=path)
            if len(pages) != 1 or pages[0] not in PAGE_AXES or ("S" in axes and not colour):
                raise VolVizError(
                    f"expected one 3D stack (axes Z, Y, X, optionally C channels and T time), got shape {shape} "
                    f"(axes {axes})",
                    path=path,
                    element=name,
                )
            size = dict(zip(axes, shape, strict=True))
            steps = size.get("T", 1)
            time_step = check_time_step(time_step, steps, path)
            channels = size.get("C", 1)
            nz = size[pages[0]]
            check_dtype(series.dtype, path, name)
            compression = series.keyframe.compression
            compressed = compression != tifffile.COMPRESSION.NONE
            # The stack as stored (decompressed pages), then colour samples in float64 for luminance.
            check_allocation(
                (size["X"], size["Y"], nz * channels),
                path,
                name,
                dtype=series.dtype,
                compressed=compressed,
                scaled=colour,
                components=size.get("S", 1) if colour else 1,
            )
            if compressed:
                _require_capped_codecs(compression, path, name)
            try:
                stack = series.asarray()
            except (ValueError, OSError, EOFError) as err:
                raise VolVizError(f"truncated or unreadable pixel data ({err})", path=path, element=name) from None
            except RuntimeError as err:  # imagecodecs' errors: a segment past its page's size, a damaged stream
                raise VolVizError(
                    f"compressed pixel data ({getattr(compression, 'name', compression)}) that does not decode to "
                    f"its pages' size ({err})",
                    path=path,
                    element=name,
                ) from None
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=path, element=name)
            spacing = tiff_spacing(tif, path)
            names = _channel_names(tif, channels, name) if channels > 1 else [name]
    if colour:
        stack = _luminance(np.moveaxis(stack, axes.index("S"), -1))
        axes = axes.replace("S", "")
    if "T" in axes:
        stack = np.take(stack, time_step, axis=axes.index("T"))
        axes = axes.replace("T", "")
    if "C" not in axes:
        stack, axes = stack[None], "C" + axes
    stack = np.moveaxis(stack, [axes.index("C"), axes.index(pages[0]), axes.index("Y"), axes.index("X")], [0, 1, 2, 3])
    file_affine, unit = None, ""
    if spacing is not None:
        (sx, sy, sz), unit = spacing
        file_affine = np.diag([sx, sy, sz, 1.0])
    return channel_volumes(
        stack,
        names,
        placement,
        file_affine,
        unit,
        path=path,
        nonfinite=nonfinite,
        time_step=time_step,
        time_steps=steps,
    )


def tiff_time_steps(path) -> int:
    """The T axis length of a TIFF's one series (1 without one or for a file tifffile refuses)."""
    import tifffile

    try:
        with tifffile.TiffFile(path) as tif:
            series = tif.series
            if len(series) != 1:
                return 1
            return int(dict(zip(series[0].axes, series[0].shape, strict=True)).get("T", 1))
    except (tifffile.TiffFileError, ValueError, OSError):
        return 1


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
    # Slices read one by one (colour ones to float32 luminance), then stacked.
    check_allocation((width, height, len(files)), path, name, dtype=MODE_DTYPES.get(mode, np.float32))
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
        to_volume(slices_to_volume_order(stack), placement.affine(), path=path, field_name=name, nonfinite=nonfinite)
    ]
