"""Image stacks: a multi-page TIFF (tifffile), or a folder of 2D slices, single-page TIFFs
(tifffile) or PNGs (Pillow), in numeric order of their names (``slice_2`` before ``slice_10``),
of one format and one size (``read_grid`` picks the format by what the folder holds).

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
Channels (a C axis) become one Volume each, in the display colour the file gives it (OME-XML's
``Channel Color``, an ImageJ hyperstack's LUT: ``Volume.channel_color``); a T axis is time
(``time_step``).
"""

from __future__ import annotations

import logging
import re
from contextlib import contextmanager
from itertools import pairwise
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import channel_volumes, slices_to_volume_order, srgb_channel_color, to_volume
from .input_checks import check_allocation, check_dtype, check_time_step
from .placement import FROM_FILE, Placement

# ITU-R BT.601 luma weights of R, G, B.
LUMA_WEIGHTS = (0.299, 0.587, 0.114)
# Pillow modes read as one value per pixel, and the colour ones turned into luminance.
GREY_MODES = ("L", "I;16", "I;16L", "I;16B", "I", "F")
COLOUR_MODES = ("RGB",)
# What Pillow gives a slice of each mode as (colour slices become float32 luminance).
MODE_DTYPES = {"L": np.uint8, "I;16": np.uint16, "I;16L": np.uint16, "I;16B": np.uint16, "I": np.int32}
# A numbered slice: everything up to the last run of digits before ".png", that run, the suffix.
NUMBERED_PNG = re.compile(r"^(?P<prefix>.*?)(?P<number>\d+)(?P<suffix>\.png)$", re.IGNORECASE)
# The slices a folder of 2D images may hold, by extension, and the format that reads each kind;
# its other files (a microscope's notes, metadata) are no slices.
SLICE_KINDS = {".tif": "TIFF", ".tiff": "TIFF", ".png": "PNG"}
SLICE_FORMATS = {"TIFF": "tiff", "PNG": "png_stack"}
NUMBERED_SLICE = {
    "TIFF": re.compile(r"^(?P<prefix>.*?)(?P<number>\d+)(?P<suffix>\.tiff?)$", re.IGNORECASE),
    "PNG": NUMBERED_PNG,
}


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


# Sample sizes VolViz reads (tifffile unpacks other bit depths, 3 or 12 bits, into other values).
SAMPLE_BITS = (1, 8, 16, 32, 64)


def _check_pages(tif, path: Path) -> None:
    """Refuse a TIFF whose pages' tags lie about their pixel data, each page's own tags read
    (tifffile reads the pages of a series by the first one's): SamplesPerPixel under 1,
    BitsPerSample not one of SAMPLE_BITS, a PhotometricInterpretation TIFF does not define, a
    CCITT (fax) compression of a page that is not 1-bit, a page of another shape or type than
    the first, a strip or tile that is empty, runs past the end of the file or lies over the
    header, an IFD, a tag's values or another strip, and an uncompressed one whose
    StripByteCounts (TileByteCounts) are not the bytes its rows hold (tifffile reads a contiguous
    stack from its first offset, whatever the counts say)."""
    import tifffile

    size = tif.filehandle.size
    photometrics = {int(value) for value in tifffile.PHOTOMETRIC}
    first = None
    structures = [(0, 16 if tif.is_bigtiff else 8, "the TIFF header")]
    segments = []
    for index in range(len(tif.pages)):
        page = tif.pages.get(index, cache=False, aspage=True)
        element = f"page {index}"
        tags = page.tags
        samples = tags["SamplesPerPixel"].value if "SamplesPerPixel" in tags else 1
        if not isinstance(samples, int) or samples < 1:
            raise VolVizError(f"SamplesPerPixel {samples} is not a count of 1 or more", path=path, element=element)
        bits = tags["BitsPerSample"].value if "BitsPerSample" in tags else 1
        for value in bits if isinstance(bits, tuple) else (bits,):
            if value not in SAMPLE_BITS:
                raise VolVizError(
                    f"BitsPerSample {value} is not {', '.join(map(str, SAMPLE_BITS))}: VolViz reads whole samples",
                    path=path,
                    element=element,
                )
        if "PhotometricInterpretation" in tags:
            photometric = int(tags["PhotometricInterpretation"].value)
            if photometric not in photometrics:
                raise VolVizError(
                    f"PhotometricInterpretation {photometric} is not one TIFF defines", path=path, element=element
                )
        compression = int(tags["Compression"].value) if "Compression" in tags else 1
        if compression in CCITT and bits != 1:
            raise VolVizError(
                f"Compression {compression} ({CCITT[compression]}) is for 1-bit pages, this one has BitsPerSample "
                f"{bits}",
                path=path,
                element=element,
            )
        structures += _structures(tif, page)
        segments += [
            (int(o), int(o) + int(c), f"{'tile' if page.is_tiled else 'strip'} {k} of {element}")
            for k, (o, c) in enumerate(zip(page.dataoffsets, page.databytecounts, strict=False))
        ]
        described = (page.shape, page.dtype)
        if first is None:
            first = described
        elif described != first:
            raise VolVizError(
                f"holds {page.shape} of {page.dtype} where page 0 holds {first[0]} of {first[1]}",
                path=path,
                element=element,
            )
        _check_segments(page, size, path, element)
    _check_overlaps(structures, segments, path)


# TIFF's CCITT compressions (fax coding), defined for bilevel (1-bit) pages only.
CCITT = {2: "CCITT RLE", 3: "CCITT T.4", 4: "CCITT T.6", 32771: "CCITT RLE W"}


def _structures(tif, page) -> list[tuple[int, int, str]]:
    """(start, end, what) of a page's IFD and of the tag values stored outside it."""
    layout = tif.tiff
    tags = list(page.tags)
    out = [(page.offset, page.offset + layout.tagnosize + len(tags) * layout.tagsize + layout.offsetsize,
            f"the IFD of page {page.index}")]  # fmt: skip
    for tag in tags:
        if tag.valuebytecount > layout.offsetsize:
            out.append((tag.valueoffset, tag.valueoffset + tag.valuebytecount, f"tag {tag.name} of page {page.index}"))
    return out


def _check_overlaps(structures, segments, path: Path) -> None:
    """No strip or tile may lie over the TIFF header, an IFD, a tag's values or another strip:
    tifffile reads pixels from wherever the offsets point (StripOffsets 0: the header's bytes)."""
    reach = None  # (end, start, what) of the entry reaching furthest so far
    for start, end, what in sorted(structures + segments):
        if reach is not None and start < reach[0]:
            earlier_end, earlier_start, earlier = reach
            if what.startswith(("strip", "tile")) or earlier.startswith(("strip", "tile")):
                if what.startswith(("strip", "tile")):
                    segment, first, last, overlapped = what, start, end, earlier
                else:
                    segment, first, last, overlapped = earlier, earlier_start, earlier_end, what
                raise VolVizError(
                    f"{segment} (bytes {first} to {last}) overlaps {overlapped}: its offset lies",
                    path=path,
                    element=segment.split(" of ")[-1],
                )
        if reach is None or end > reach[0]:
            reach = (end, start, what)


def _check_segments(page, size: int, path: Path, element: str) -> None:
    """Each strip (tile) of ``page`` within the file and, uncompressed, of the size its rows hold."""
    counts_tag = "TileByteCounts" if page.is_tiled else "StripByteCounts"
    offsets, counts = page.dataoffsets, page.databytecounts
    if len(offsets) != len(counts):
        raise VolVizError(f"{len(offsets)} offsets for {len(counts)} {counts_tag}", path=path, element=element)
    expected = None if page.compression != 1 or page.imagedepth > 1 else _segment_bytes(page)
    for k, (offset, count) in enumerate(zip(offsets, counts, strict=True)):
        what = f"{'tile' if page.is_tiled else 'strip'} {k}"
        if count == 0 or offset + count > size:
            raise VolVizError(
                f"{counts_tag} {count} of {what} from byte {offset}: "
                + ("empty" if count == 0 else f"past the end of the file ({size} bytes)"),
                path=path,
                element=element,
            )
        if expected is not None and count != expected[k]:
            raise VolVizError(
                f"{counts_tag} {count} of {what}, but its rows hold {expected[k]} bytes uncompressed "
                f"(BitsPerSample {page.bitspersample}, SamplesPerPixel {page.samplesperpixel})",
                path=path,
                element=element,
            )


def _segment_bytes(page) -> list[int]:
    """The bytes each strip (tile) of an uncompressed page holds: whole tiles, strips of
    RowsPerStrip rows (the last of each plane what is left)."""
    import tifffile

    per_sample = page.bitspersample / 8
    contiguous = page.planarconfig == tifffile.PLANARCONFIG.CONTIG
    samples = page.samplesperpixel if contiguous else 1
    if page.is_tiled:
        tile = page.tilewidth * page.tilelength * max(page.tiledepth, 1) * samples
        return [int(np.ceil(tile * per_sample))] * len(page.dataoffsets)
    rows = max(1, min(page.rowsperstrip or page.imagelength, page.imagelength))
    per_plane = -(-page.imagelength // rows)
    row_bytes = int(np.ceil(page.imagewidth * samples * per_sample))
    return [min(rows, page.imagelength - (k % per_plane) * rows) * row_bytes for k in range(len(page.dataoffsets))]


def _short_strips_reason(message: str, page) -> str:
    """Why tifffile found a compressed strip shorter than its page: the tags it was decoded by."""
    if "truncated" not in message:
        return ""
    return (
        f": its strips decode to fewer bytes than BitsPerSample {page.bitspersample} x SamplesPerPixel "
        f"{page.samplesperpixel} x {page.imagewidth} x {page.imagelength} pixels need (a tag lies, or the data is cut)"
    )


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
    from .placement import length_unit_scale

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


def _ome_channel_color(value) -> tuple | None:
    """OME-XML's Channel Color, a signed 32-bit integer of R, G, B, A bytes from the most
    significant (-1: opaque white), as linear RGB; None where it is no integer."""
    try:
        rgba = int(value) & 0xFFFFFFFF
    except (TypeError, ValueError):
        return None
    return srgb_channel_color(((rgba >> 24) & 255, (rgba >> 16) & 255, (rgba >> 8) & 255))


def _lut_color(lut) -> tuple | None:
    """An ImageJ LUT's ((3, 256) R, G, B) brightest entry (by BT.601 luma) as linear RGB; None
    for what is no LUT or an all-black one."""
    lut = np.asarray(lut)
    if lut.ndim != 2 or lut.shape[0] != 3 or lut.shape[1] < 1 or lut.dtype.kind not in "iu":
        return None
    luma = np.asarray(LUMA_WEIGHTS) @ lut.astype(np.float64)
    brightest = int(np.argmax(luma))
    if luma[brightest] <= 0:
        return None
    scale = 255.0 / 65535.0 if lut.max() > 255 else 1.0  # 16-bit LUTs (TIFF colour maps) to 8 bits
    return srgb_channel_color(lut[:, brightest].astype(np.float64) * scale)


def _channel_colors(tif, count: int) -> list:
    """The display colour each channel has in the file (linear RGB, or None): OME-XML's Channel
    Color, an ImageJ hyperstack's LUTs."""
    colors = [None] * count
    if tif.is_ome:
        channels = _ome_pixels(tif).get("Channel", [])
        channels = channels if isinstance(channels, list) else [channels]
        for k, channel in enumerate(channels[:count]):
            if isinstance(channel, dict) and channel.get("Color") is not None:
                colors[k] = _ome_channel_color(channel["Color"])
    elif tif.is_imagej:
        luts = (tif.imagej_metadata or {}).get("LUTs") or []
        for k, lut in enumerate(list(luts)[:count]):
            colors[k] = _lut_color(lut)
    return colors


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
    if path.is_dir():
        return _read_tiff_slices(path, placement=placement, field_name=field_name, nonfinite=nonfinite)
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
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=path)
            _check_pages(tif, path)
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
                raise VolVizError(
                    f"truncated or damaged TIFF ({errors[0]}){_short_strips_reason(errors[0], series.keyframe)}",
                    path=path,
                    element=name,
                )
            spacing = tiff_spacing(tif, path)
            names = _channel_names(tif, channels, name) if channels > 1 else [name]
            colors = _channel_colors(tif, channels)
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
        colors=colors,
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
        return _folder_slices(path, "PNG")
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
    return _in_numeric_order(matches, path)


def slice_kind(folder) -> str | None:
    """The kind of 2D slices ``folder`` holds ("TIFF", "PNG"; where it mixes them, the kind
    most of them are), None where it holds none."""
    kinds = [SLICE_KINDS[f.suffix.lower()] for f in _slice_candidates(Path(folder))]
    return max(dict.fromkeys(kinds), key=kinds.count) if kinds else None


def _slice_candidates(folder: Path) -> list[Path]:
    """The files of ``folder`` that are slices by their extension (SLICE_KINDS), by name."""
    return sorted(
        f for f in folder.iterdir() if f.suffix.lower() in SLICE_KINDS and not f.name.startswith(".") and f.is_file()
    )


def _folder_slices(folder: Path, kind: str) -> tuple[list[Path], str]:
    """The numbered ``kind`` slices of ``folder`` in numeric order and their prefix; a folder
    mixing kinds is refused naming the first file of the fewer kind, one of the other kind
    says what it holds."""
    files = _slice_candidates(folder)
    held = slice_kind(folder)
    odd = next((f for f in files if SLICE_KINDS[f.suffix.lower()] != held), None)
    if odd is not None:
        raise VolVizError(
            f"is a {SLICE_KINDS[odd.suffix.lower()]} slice in a folder of {held} slices: a folder of slices "
            "holds one format (move it out, or convert it)",
            path=folder,
            element=odd.name,
        )
    if held is not None and held != kind:
        raise VolVizError(
            f"holds {held} slices, not {kind} (read it without a format, or with --format {SLICE_FORMATS[held]})",
            path=folder,
        )
    example = "slice_000.png, slice_001.png" if kind == "PNG" else "slice_000.tif, slice_001.tif"
    extension = ".png" if kind == "PNG" else ".tif"
    matches = [(f, NUMBERED_SLICE[kind].match(f.name)) for f in files]
    matches = [(f, m) for f, m in matches if m]
    prefixes = sorted({f"{m['prefix']}<n>{m['suffix']}" for _, m in matches})
    if not matches:
        raise VolVizError(f"holds no numbered {extension} slices (named like {example}, ...)", path=folder)
    if len(prefixes) > 1:
        raise VolVizError(
            f"holds several numbered {extension} sets ({', '.join(prefixes)}); give one slice of the set to read",
            path=folder,
        )
    return _in_numeric_order(matches, folder)


def _in_numeric_order(matches, path: Path) -> tuple[list[Path], str]:
    """(file, NUMBERED match) of one set's slices in numeric order (2 before 10) and the set's
    prefix; refused where two have one number or the numbers skip one."""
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


# PNG colour types and their samples a pixel; Adam7's passes as (first column, first row, column step, row step).
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_SAMPLES = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
ADAM7 = ((0, 0, 8, 8), (4, 0, 8, 8), (0, 4, 4, 8), (2, 0, 4, 4), (0, 2, 2, 4), (1, 0, 2, 2), (0, 1, 1, 2))


def _png_stream_bytes(width: int, height: int, depth: int, colour: int, interlaced: bool) -> int:
    """The bytes a PNG's IDAT stream inflates to: each row of each (Adam7) pass, its filter byte first."""
    bits = PNG_SAMPLES.get(colour, 1) * depth
    passes = ADAM7 if interlaced else ((0, 0, 1, 1),)
    total = 0
    for x0, y0, dx, dy in passes:
        columns, rows = -(-(width - x0) // dx), -(-(height - y0) // dy)
        if columns > 0 and rows > 0:
            total += rows * (1 + -(-columns * bits // 8))
    return total


def _check_png_stream(file: Path, path: Path) -> None:
    """Refuse a PNG slice whose IDAT stream inflates to more or fewer bytes than its IHDR's
    rows need: Pillow decodes a complete stream that ends early and fills the rest of the
    image with zeros. The chunks are walked with Pillow's own ChunkStream; the stream is
    inflated here, never past the bytes expected."""
    import struct
    import zlib

    from PIL import PngImagePlugin

    with open(file, "rb") as handle:
        if handle.read(8) != PNG_SIGNATURE:
            return  # not a PNG: Pillow says what it is
        chunks = PngImagePlugin.ChunkStream(handle)
        decompressor, held, expected = zlib.decompressobj(), 0, None
        try:
            while True:
                kind, _, length = chunks.read()
                data = handle.read(length)
                handle.read(4)  # the CRC, which Pillow checks
                if len(data) < length:
                    raise VolVizError(
                        f"truncated or unreadable pixels (its {kind.decode('latin-1')} chunk is cut short)",
                        path=path,
                        element=file.name,
                    )
                if kind == b"IHDR":
                    width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", data[:13])
                    expected = _png_stream_bytes(width, height, depth, colour, interlace == 1)
                elif kind == b"IDAT" and expected is not None and not decompressor.eof:
                    held += len(decompressor.decompress(data, expected + 1 - held))
                    if held > expected:
                        break
                elif kind == b"IEND":
                    break
        except (SyntaxError, struct.error, zlib.error, OSError) as err:
            raise VolVizError(f"unreadable PNG chunks ({err})", path=path, element=file.name) from None
    if expected is not None and held != expected:
        amount = f"more than the {expected}" if held > expected else f"{held} of the {expected}"
        raise VolVizError(
            f"its pixel data (IDAT) inflates to {amount} bytes its {width} x {height} pixels need: the stream "
            "does not match the image (Pillow would fill what is missing with zeros)",
            path=path,
            element=file.name,
        )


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
            if image.format == "PNG":
                _check_png_stream(file, path)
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


@contextmanager
def _tiff_slice(file: Path, folder: Path):
    """A TIFF slice of ``folder`` opened and checked (``_check_pages``): (its one series, whether
    it is RGB, tifffile's ERROR records) while open; a file of several pages, or of no 2D
    image, refused naming it."""
    import tifffile

    with _tifffile_errors() as errors:
        try:
            tif = tifffile.TiffFile(file)
        except (tifffile.TiffFileError, ValueError, OSError) as err:
            raise VolVizError(f"cannot read as TIFF ({err})", path=folder, element=file.name) from None
        with tif:
            pages = len(tif.pages)
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=folder, element=file.name)
            if pages != 1:
                raise VolVizError(
                    f"holds {pages} pages, not one 2D slice (a stack of its own: give the file itself)",
                    path=folder,
                    element=file.name,
                )
            _check_pages(tif, file)
            series = tif.series[0]
            colour = series.keyframe.photometric == tifffile.PHOTOMETRIC.RGB and "S" in series.axes
            if series.axes.replace("S", "") != "YX" or ("S" in series.axes and not colour):
                raise VolVizError(
                    f"expected a 2D slice (rows, columns; or RGB), got shape {series.shape} (axes {series.axes})",
                    path=folder,
                    element=file.name,
                )
            yield series, colour, errors


def _read_tiff_slices(folder: Path, *, placement: Placement, field_name: str | None, nonfinite: str) -> list:
    """One Volume from a folder of single-page TIFF slices, stacked as z in numeric order of
    their names (``_folder_slices``), all of one size and type (RGB ones as luminance)."""
    files, prefix = _folder_slices(folder, "TIFF")
    name = field_name or prefix.rstrip("_-. ") or folder.name
    first = None
    for file in files:
        with _tiff_slice(file, folder) as (series, colour, _):
            size = dict(zip(series.axes, series.shape, strict=True))
            described = ((size["X"], size["Y"]), str(series.dtype), "RGB" if colour else "grey")
            compression = series.keyframe.compression
        if first is None:
            first = (file, *described, compression)
        elif described != first[1:4]:
            (w, h), dtype, kind = described
            (w0, h0), dtype0, kind0 = first[1:4]
            raise VolVizError(
                f"is {w}x{h} pixels of {dtype} {kind}, but the first slice {first[0].name} is {w0}x{h0} pixels of "
                f"{dtype0} {kind0}",
                path=folder,
                element=file.name,
            )
    (width, height), dtype, kind, compression = first[1:]
    check_dtype(dtype, folder, first[0].name)
    colour = kind == "RGB"
    compressed = int(compression) != 1
    check_allocation(
        (width, height, len(files)),
        folder,
        name,
        dtype=dtype,
        compressed=compressed,
        scaled=colour,
        components=3 if colour else 1,
    )
    if compressed:
        _require_capped_codecs(compression, folder, first[0].name)
    slices = []
    for file in files:
        with _tiff_slice(file, folder) as (series, rgb, errors):
            try:
                pixels = series.asarray()
            except (ValueError, OSError, EOFError, RuntimeError) as err:
                raise VolVizError(
                    f"truncated or unreadable pixel data ({err})", path=folder, element=file.name
                ) from None
            if errors:
                raise VolVizError(f"truncated or damaged TIFF ({errors[0]})", path=folder, element=file.name)
            if rgb:
                pixels = _luminance(np.moveaxis(pixels, series.axes.index("S"), -1))
        slices.append(pixels)
    return [
        to_volume(
            slices_to_volume_order(np.stack(slices)),
            placement.affine(),
            path=folder,
            field_name=name,
            nonfinite=nonfinite,
        )
    ]
