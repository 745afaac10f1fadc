"""Neuroimaging formats through nibabel's own loader: NIfTI-1/2 (``.nii``, ``.nii.gz``,
and ``.hdr``/``.img`` pairs), Analyze 7.5, FreeSurfer MGH/MGZ, MINC 1 and 2, Philips
PAR/REC and AFNI BRIK/HEAD.

Placement: nibabel's ``img.affine`` (for NIfTI the sform, else the qform, else the
voxel sizes), which maps voxel index (i, j, k) to RAS+ world coordinates:
+x right, +y anterior, +z superior, VolViz's world axes, so it is used as is.
Lengths are in the unit NIfTI's header states (``xyzt_units``) and millimetres in
the other formats (their world is scanner millimetres), placed in metres
(``Placement.scale`` overrides; a NIfTI header that states no unit is taken as
millimetres, as NIfTI's readers take it (FSL, nibabel's users, ITK), and the Volume says so:
``placement_note``).

Values: nibabel's scaling (``scl_slope``/``scl_inter``, MINC's and PAR/REC's) is
applied by its array proxy, so integer data with a non-trivial scaling become
floats. Only the voxels of the one 3D volume asked for (``time_step`` along a 4D
image's last axis) are read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import placed_vector_volume, placed_volume
from .input_checks import check_allocation, check_dtype, check_time_step
from .placement import FROM_FILE, Placement

# name: (label, extensions, the length unit when the header states none)
FORMATS = {
    "nifti": ("NIfTI", (".nii", ".nii.gz"), "mm"),
    "analyze": ("Analyze / NIfTI pair", (".hdr", ".img"), "mm"),
    "mgh": ("FreeSurfer MGH / MGZ", (".mgh", ".mgz"), "mm"),
    "minc": ("MINC 1 / 2", (".mnc",), "mm"),
    "parrec": ("Philips PAR/REC", (".par", ".rec"), "mm"),
    "afni": ("AFNI BRIK/HEAD", (".head", ".brik", ".brik.gz"), "mm"),
}
EXTENSIONS = tuple(sorted((ext for _, exts, _ in FORMATS.values() for ext in exts), key=len, reverse=True))


def _stem(path: Path) -> str:
    name = path.name
    for ext in EXTENSIONS:
        if name.lower().endswith(ext):
            return name[: -len(ext)]
    return path.stem


def _label(path: Path) -> str:
    """The format's name, by the file's extension ("image" when none matches)."""
    name = path.name.lower()
    for label, extensions, _ in FORMATS.values():
        if name.endswith(extensions):
            return label
    return "image"


# The most a NIfTI file's header extensions (between its header and vox_offset: DICOM tags,
# CIFTI's XML, ...) may take: nibabel reads them whole, and a gzipped file of 2.3 MB whose
# vox_offset says 512 MiB made it allocate 570 MB (tests/core/test_fuzz.py).
MAX_EXTENSIONS_BYTES = 256 << 20


def _check_extensions_size(path: Path) -> None:
    """Refuse a single-file NIfTI (``.nii``, ``.nii.gz``) whose vox_offset puts its voxels past
    MAX_EXTENSIONS_BYTES, before nibabel reads the extensions up to there (NIfTI-1: a float32
    at byte 108; NIfTI-2: an int64 at byte 168; either byte order by sizeof_hdr)."""
    import gzip
    import struct
    import zlib

    name = path.name.lower()
    if not name.endswith((".nii", ".nii.gz")):
        return
    try:
        with gzip.open(path, "rb") if name.endswith(".gz") else open(path, "rb") as handle:
            head = handle.read(176)
    except (OSError, EOFError, zlib.error):
        return  # nibabel's own load says what is wrong with it
    if len(head) < 176:
        return
    sizes = {struct.unpack_from(f"{order}i", head, 0)[0] for order in "<>"}
    if not sizes & {348, 540}:
        _refuse_header_size(min(sizes, key=abs), path)
    for order in "<>":
        size = struct.unpack_from(f"{order}i", head, 0)[0]
        if size in (348, 540):
            offset = (
                struct.unpack_from(f"{order}f", head, 108)[0]
                if size == 348
                else struct.unpack_from(f"{order}q", head, 168)[0]
            )
            if not offset <= MAX_EXTENSIONS_BYTES:  # NaN too
                raise VolVizError(
                    f"vox_offset {offset:.6g} puts its voxels past {MAX_EXTENSIONS_BYTES >> 20} MiB of header "
                    "extensions (nibabel would read them all into memory)",
                    path=path,
                    element="header",
                )
            return


MGH_SCAN_PARAMETERS = 20  # TR, flip angle, TE, TI, FoV: five float32 after the voxels
MGH_MAX_TAIL = 16 << 20  # bytes of tags after them VolViz reads through (FreeSurfer writes a few kB)


def _check_mgh_tail(image, path: Path) -> None:
    """An MGH/MGZ file holds its voxels, then nothing or the five scan parameters, then tags
    (big-endian: an int32 tag, an int64 length, that many bytes). nibabel reads the voxels its
    dims and type describe and does not look further: a header whose dims or type claim fewer
    voxels than the file holds read as other data. Refused when what follows the voxels is not
    that (read as the file holds it, inflated for .mgz, never past MGH_MAX_TAIL)."""
    import gzip
    import struct
    import zlib

    footer = int(image.header.get_footer_offset())
    opener = gzip.open if path.name.lower().endswith(".mgz") else open
    try:
        with opener(path, "rb") as handle:
            handle.seek(footer)
            tail = handle.read(MGH_MAX_TAIL + 1)
    except (OSError, EOFError, zlib.error) as err:
        raise VolVizError(f"unreadable data ({err})", path=path, element="voxel data") from None
    what = (
        f"holds {len(tail)} bytes after its voxels ({tuple(int(n) for n in image.shape)} of "
        f"{image.get_data_dtype()}) that are not MGH's scan parameters and tags: its dims or type may lie"
    )
    if len(tail) > MGH_MAX_TAIL or 0 < len(tail) < MGH_SCAN_PARAMETERS:
        raise VolVizError(what, path=path, element="voxel data")
    at = MGH_SCAN_PARAMETERS if tail else 0
    while at < len(tail):
        if at + 12 > len(tail):
            raise VolVizError(what, path=path, element="voxel data")
        tag, length = struct.unpack_from(">iq", tail, at)
        if not 0 < tag < 1000 or not 0 <= length <= len(tail) - at - 12:
            raise VolVizError(what, path=path, element="voxel data")
        at += 12 + length


def _refuse_header_size(size: int, path: Path) -> None:
    raise VolVizError(
        f"sizeof_hdr {size} is not 348 (NIfTI-1, Analyze) or 540 (NIfTI-2): not such a header, or a damaged "
        "one (nibabel would take it for 348)",
        path=path,
        element="sizeof_hdr",
    )


def _check_header_fields(image, path: Path) -> None:
    """Refuse the NIfTI and Analyze header fields nibabel reads past (its loader fixes them, or
    ignores them): a sizeof_hdr that is not the header's size, a bitpix that disagrees with the
    datatype (nibabel reads by the datatype), an infinite scl_slope (nibabel reads the values
    unscaled). The header is read again as the file holds it (``check=False``: unfixed). A
    scl_slope of NaN (nibabel's own "no scaling") or 0 (the standard's) is not a lie."""
    import nibabel
    from nibabel.openers import ImageOpener

    header = image.header
    holder = image.file_map.get("header", image.file_map.get("image"))  # a pair's .hdr, or the .nii itself
    if not isinstance(header, nibabel.analyze.AnalyzeHeader) or holder is None:
        return
    source = holder.filename
    if source is None:
        return
    with ImageOpener(source) as handle:
        raw = type(header).from_fileobj(handle, check=False)
    size, expected = int(raw["sizeof_hdr"]), int(type(header).template_dtype.itemsize)
    if size != expected:
        _refuse_header_size(size, path)
    try:
        dtype = raw.get_data_dtype()
    except Exception:  # noqa: BLE001  (nibabel's own types for an unknown code: its loader said it already)
        return
    bitpix = int(raw["bitpix"])
    if bitpix != dtype.itemsize * 8:
        raise VolVizError(
            f"bitpix {bitpix} disagrees with its datatype {dtype.name} ({dtype.itemsize * 8} bits): nibabel reads by "
            "the datatype, so one of them lies",
            path=path,
            element="bitpix",
        )
    if "scl_slope" in raw:
        slope = float(raw["scl_slope"])
        if np.isinf(slope):
            raise VolVizError(
                f"scl_slope {slope:g} is not a scale factor (a finite number; 0 or NaN for none): nibabel would read "
                "the values unscaled",
                path=path,
                element="scl_slope",
            )


def _load(path: Path):
    import nibabel
    from nibabel.filebasedimages import ImageFileError
    from nibabel.spatialimages import HeaderDataError

    try:
        return nibabel.load(path)
    except FileNotFoundError as err:  # the header's own, or its data file's (a .PAR's .REC)
        missing = Path(err.filename) if err.filename else path
        if missing.name != path.name:
            raise VolVizError(f"unreadable voxel data: its data file {missing.name} is missing", path=path) from None
        raise VolVizError("file not found", path=path) from None
    except (ImageFileError, HeaderDataError, ValueError, EOFError, OSError) as err:
        raise VolVizError(f"unreadable {_label(path)} header ({err})", path=path, element="header") from None


def read_nibabel(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
    time_step: int = 0,
) -> list:
    """One Volume from a 3D image that nibabel reads, or step ``time_step`` of a 4D one (its
    fourth axis: time, or volumes of a series), which says how many steps the file holds.

    The field is named after the file (without its extension) unless ``field_name`` is given.
    """
    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    _check_extensions_size(path)
    image = _load(path)
    _check_header_fields(image, path)
    if type(image).__name__ == "MGHImage":
        _check_mgh_tail(image, path)
    name = field_name or _stem(path)
    shape = tuple(int(n) for n in image.shape)
    if len(shape) == 5 and shape[3] == 1 and shape[4] == 3:
        return [_vector_image(image, path, name, placement, nonfinite)]
    if len(shape) not in (3, 4):
        raise VolVizError(
            f"expected a 3D (or 4D) image or a vector image (x, y, z, 1, 3), got shape {shape}", path=path, element=name
        )
    axis = _time_axis(image, path, name)
    count = shape[axis] if axis is not None else 1
    time_step = check_time_step(time_step, count, path)
    space = tuple(n for a, n in enumerate(shape) if a != axis)
    check_dtype(image.get_data_dtype(), path, name)
    check_allocation(
        space,
        path,
        name,
        dtype=image.get_data_dtype(),
        compressed=path.name.lower().endswith((".gz", ".mgz", ".bz2")),
        scaled=_is_scaled(image),
    )
    _check_data_length(image, path)
    try:
        # Slicing the proxy reads only that volume and applies scl_slope / scl_inter.
        if axis is None:
            data = np.asanyarray(image.dataobj)
        else:
            data = np.asanyarray(image.dataobj[(slice(None),) * axis + (time_step,)])
    except (OSError, ValueError, EOFError) as err:
        raise VolVizError(f"truncated or unreadable voxel data ({err})", path=path, element=name) from None
    unit = _length_unit(image)
    note = ""
    if not unit and placement.scale is None:  # a NIfTI header that states none: as NIfTI's readers take it
        unit = FORMATS["nifti"][2]
        note = f"no unit stated: taken as {unit}, as NIfTI readers do"
    return [
        placed_volume(
            data,
            placement,
            image.affine,
            unit,
            path=path,
            field_name=name,
            nonfinite=nonfinite,
            time_step=time_step,
            time_steps=count,
            labels=_is_label_map(image),
            placement_note=note,
        )
    ]


def _vector_image(image, path: Path, name: str, placement: Placement, nonfinite: str):
    """A NIfTI vector image (x, y, z, 1, 3: NIfTI's fifth dimension holds a voxel's values,
    as a displacement or velocity field is stored) as its magnitude carrying the vector."""
    space = tuple(int(n) for n in image.shape[:3])
    check_dtype(image.get_data_dtype(), path, name)
    check_allocation(space, path, name, dtype=image.get_data_dtype(), components=3,
                     compressed=path.name.lower().endswith((".gz", ".bz2")), scaled=_is_scaled(image))  # fmt: skip
    _check_data_length(image, path)
    try:
        data = np.asanyarray(image.dataobj)[:, :, :, 0, :]
    except (OSError, ValueError, EOFError) as err:
        raise VolVizError(f"truncated or unreadable voxel data ({err})", path=path, element=name) from None
    unit = _length_unit(image)
    note = ""
    if not unit and placement.scale is None:
        unit = FORMATS["nifti"][2]
        note = f"no unit stated: taken as {unit}, as NIfTI readers do"
    return placed_vector_volume(data, placement, image.affine, unit, path=path, field_name=name, nonfinite=nonfinite,
                                placement_note=note)  # fmt: skip


def _check_data_length(image, path: Path) -> None:
    """A NIfTI or Analyze image file must hold exactly the voxels its header describes from
    its offset on, every time step included: a longer or shorter one is refused (nibabel
    reads the bytes one volume needs and would take a wrong header's shape of a longer
    file, or a 4D file cut after its first step). A gzipped one is checked by its trailer's
    length (ISIZE); where that differs (a multi-member stream, or more than 4 GiB) by
    inflating it in 1 MiB reads, never holding more."""
    import nibabel

    proxy = image.dataobj
    target = image.file_map["image"].filename if "image" in image.file_map else None
    if not isinstance(image, nibabel.analyze.AnalyzeImage) or target is None or not hasattr(proxy, "offset"):
        return  # MGH has optional tags after its voxels; MINC, PAR/REC and AFNI are read by their own rules
    target = Path(target)
    if not target.is_file():
        raise VolVizError(f"unreadable voxel data: its data file {target.name} is missing", path=path)
    offset = int(proxy.offset)
    expected = int(np.prod(proxy.shape, dtype=np.int64)) * np.dtype(proxy.dtype).itemsize
    gzipped = target.name.lower().endswith(".gz")
    if gzipped:
        held = _gzip_length(target, offset + expected) - offset
    else:
        held = target.stat().st_size - offset
    layout = f"{tuple(proxy.shape)} of {np.dtype(proxy.dtype)}"
    described = f"the {expected} bytes of voxel data its header describes ({layout})"
    if held < expected:
        raise VolVizError(
            f"truncated: holds {max(held, 0)} bytes after its header's offset {offset}, fewer than {described}",
            path=path,
            element="voxel data",
        )
    if held > expected:
        amount = f"more than {expected}" if gzipped and held == expected + 1 else held
        raise VolVizError(
            f"holds {amount} bytes after its header's offset {offset}, longer than {described}: the header "
            "does not match the data",
            path=path,
            element="voxel data",
        )


def _gzip_length(path: Path, expected: int) -> int:
    """The inflated length of a gzip file, or ``expected`` + 1 when it is longer (read no further)."""
    import gzip
    import zlib

    with open(path, "rb") as handle:
        handle.seek(0, 2)
        if handle.tell() >= 18:
            handle.seek(-4, 2)
            if int.from_bytes(handle.read(4), "little") == expected % (1 << 32) and expected < (1 << 32):
                return expected
    length = 0
    try:
        with gzip.open(path, "rb") as stream:
            while length <= expected:
                chunk = stream.read(1 << 20)
                if not chunk:
                    break
                length += len(chunk)
    except (OSError, EOFError, zlib.error) as err:
        raise VolVizError(f"damaged gzip stream ({err})", path=path, element="voxel data") from None
    return min(length, expected + 1)


def _is_scaled(image) -> bool:
    """Whether nibabel scales the stored values (a NIfTI slope or intercept): it reads them
    as float64 then."""
    slope, inter = getattr(image.dataobj, "slope", 1.0), getattr(image.dataobj, "inter", 0.0)
    return bool(np.isfinite(slope) and slope != 1.0) or bool(np.isfinite(inter) and inter != 0.0)


def _is_label_map(image) -> bool:
    """A NIfTI header's intent says label map (NIFTI_INTENT_LABEL)."""
    from ..label_maps import NIFTI_INTENT_LABEL

    header = image.header
    try:
        return "intent_code" in header and int(header["intent_code"]) == NIFTI_INTENT_LABEL
    except (TypeError, ValueError):
        return False


def time_steps_of(path) -> int:
    """The steps along a 4D image's time axis (1 for a 3D one), from the header."""
    image = _load(Path(path))
    axis = _time_axis(image, Path(path), _stem(Path(path)))
    return int(image.shape[axis]) if axis is not None else 1


def _time_axis(image, path: Path, name: str) -> int | None:
    """The axis of a 4D image's steps (None for 3D): the fourth, except in MINC, whose
    dimensions come in the file's order with the spatial ones last in nibabel's affine:
    there it is the one dimension that is not x, y or z space (time, first in MINC's
    convention and in nibabel's own 4D test files)."""
    if len(image.shape) != 4:
        return None
    if not type(image).__name__.startswith("Minc"):
        return 3
    minc = getattr(image.dataobj, "minc_file", None)
    names = list(getattr(minc, "_dim_names", ()))
    spatial = set(getattr(minc, "_spatial_dims", ()))
    others = [a for a, n in enumerate(names) if n not in spatial]
    if len(names) != 4 or len(others) != 1 or others[0] != 0:
        raise VolVizError(
            f"a 4D MINC image (shape {tuple(image.shape)}, dimensions {names or 'unknown'}) whose steps are not "
            "its first dimension is not read; give a 3D MINC file",
            path=path,
            element=name,
        )
    return 0


def _length_unit(image) -> str:
    """The spatial unit of the image's affine: what a NIfTI header states (``xyzt_units``,
    "" when it states none); millimetres for every other format nibabel reads (Analyze,
    MGH, MINC, PAR/REC and AFNI place in scanner millimetres)."""
    from nibabel import Nifti1Image, Nifti1Pair, Nifti2Image, Nifti2Pair

    if not isinstance(image, Nifti1Image | Nifti1Pair | Nifti2Image | Nifti2Pair):
        return "mm"
    try:
        unit = image.header.get_xyzt_units()[0]
    except (AttributeError, KeyError, ValueError):
        return ""
    return "" if unit in (None, "unknown") else str(unit)
