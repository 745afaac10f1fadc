"""DICOM series (one 2D slice per file) and multi-frame files through pydicom.

Given one file, its series is every file in the same folder with the same
SeriesInstanceUID; given a folder, the one series in it (or ``series_uid``). Files that
are one instance (the same SOPInstanceUID: a slice exported twice, or once uncompressed
and once compressed) count once: the file given, else the first by name.
Headers are read first (without pixels), checked and sorted; pixels only
after the allocation check.

Axes and placement: i is the column and j the row of a slice, k the slice
in order along the slice normal (row cosines x column cosines). Pixel
(column c, row r) of slice k sits at ``P_k + c * dc * X + r * dr * Y`` with
X, Y the ImageOrientationPatient row and column cosines, PixelSpacing =
[dr (between rows), dc (between columns)] and P_k the slice's
ImagePositionPatient; the k step is the mean step between the sorted
positions (which must be uniform within 1 %). DICOM's patient space is LPS;
it is converted to VolViz's RAS-like world (+x right, +y anterior, +z
superior) by negating the x and y rows of the affine. Lengths are DICOM's
millimetres, placed in metres (``Placement.scale`` overrides).

Values: RescaleSlope and RescaleIntercept are applied per slice (Hounsfield
units for CT, whose field is named "HU" with units "HU"); other modalities
are named after the file or folder. MONOCHROME1 images are not inverted:
the values are the data, not the display.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import placed_volume
from .input_checks import check_allocation, check_dtype
from .placement import FROM_FILE, Placement

# World = LPS_TO_RAS @ LPS point: DICOM's left-posterior-superior to right-anterior-superior.
LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])
# Slice positions along the normal may vary by this fraction of the median step.
SLICE_STEP_TOLERANCE = 0.01
# Orientation cosines and pixel spacings of one series agree to this (absolute, relative).
GEOMETRY_TOLERANCE = 1e-4
REQUIRED_KEYWORDS = ("Rows", "Columns", "PixelSpacing", "ImageOrientationPatient", "ImagePositionPatient")
UNDEFINED_LENGTH = 0xFFFFFFFF  # an encapsulated (compressed) value's length: its items say it


def _header(file: Path, path: Path, *, must_be_dicom: bool):
    """The file's header without pixel data, or None for a non-DICOM file (when that is allowed)."""
    import pydicom
    from pydicom.errors import InvalidDicomError

    try:
        header = pydicom.dcmread(file, stop_before_pixels=True)
        _check_values_within_file(header, file, path)
        return header
    except InvalidDicomError as err:
        if must_be_dicom:
            raise VolVizError(f"not a DICOM file ({err})", path=path, element=file.name) from None
        if _looks_like_dicom(file):
            raise VolVizError(
                f"is named or marked as DICOM but is not a readable DICOM file ({err}): cut short or damaged; "
                "leaving it out would read the series without it",
                path=path,
                element=file.name,
            ) from None
        return None
    except (OSError, ValueError, EOFError, KeyError, TypeError) as err:
        raise VolVizError(f"unreadable DICOM header ({err})", path=path, element=file.name) from None


def _check_values_within_file(header, file: Path, path: Path) -> None:
    """Refuse a header one of whose elements' values runs past the end of the file: pydicom
    reads what the file holds of it (a SeriesInstanceUID cut short is another series, and the
    slice would be left out of its own). Checked on the elements as read, before conversion."""
    size = file.stat().st_size
    for tag in list(header.keys()):
        raw = header.get_item(tag)
        length, start = getattr(raw, "length", None), getattr(raw, "value_tell", None)
        if length is None or start is None or length == UNDEFINED_LENGTH:
            continue
        if start + length > size:
            keyword = getattr(raw, "keyword", None) or pydicom_keyword(tag)
            raise VolVizError(
                f"is not a readable DICOM file: its {keyword} declares {length} bytes from byte {start}, but the file "
                f"holds {max(size - start, 0)}: cut short",
                path=path,
                element=file.name,
            )


def pydicom_keyword(tag) -> str:
    from pydicom.datadict import keyword_for_tag

    return keyword_for_tag(tag) or str(tag)


def _looks_like_dicom(file: Path) -> bool:
    """Whether a file that pydicom does not read claims to be DICOM: its .dcm name, or the DICM
    marker of a Part 10 file at byte 128 (what ``readers._holds_dicom`` looks for)."""
    if file.suffix.lower() == ".dcm":
        return True
    with open(file, "rb") as handle:
        handle.seek(128)
        return handle.read(4) == b"DICM"


MEDIA_STORAGE_DIRECTORY = "1.2.840.10008.1.3.10"  # a DICOMDIR's SOP class: no series of its own


def _is_directory_record(header) -> bool:
    meta = getattr(header, "file_meta", None) or {}
    return str(meta.get("MediaStorageSOPClassUID", "")) == MEDIA_STORAGE_DIRECTORY


@dataclass(frozen=True)
class SeriesSummary:
    """One DICOM series of a folder, as ``info`` and the errors list them."""

    uid: str
    description: str
    modality: str
    slices: int

    def as_dict(self) -> dict:
        return {"uid": self.uid, "description": self.description, "modality": self.modality, "slices": self.slices}

    def describe(self) -> str:
        modality, description = self.modality or "no modality", self.description or "no description"
        return f"{self.uid} ({modality}, {self.slices} slices, {description})"


def _summaries(series: dict) -> list[SeriesSummary]:
    return [
        SeriesSummary(
            uid,
            str(slices[0][1].get("SeriesDescription", "") or ""),
            str(slices[0][1].get("Modality", "") or ""),
            len(slices),
        )
        for uid, slices in series.items()
    ]


def dicom_series_in(path) -> list[SeriesSummary]:
    """Every DICOM series in ``path`` (a folder, or a file's folder), in file-name order."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    return _summaries(_series_of_folder(folder, path))


def _series_of_folder(folder: Path, path: Path) -> dict:
    series: dict[str, list] = {}
    for file in sorted(f for f in folder.iterdir() if f.is_file()):
        header = _header(file, path, must_be_dicom=False)
        if header is None:
            continue
        if header.get("SeriesInstanceUID") is not None:
            series.setdefault(str(header.SeriesInstanceUID), []).append((file, header))
        elif _looks_like_dicom(file) and not _is_directory_record(header):
            # pydicom reads a file cut inside its header as the elements before the cut.
            raise VolVizError(
                "is named or marked as DICOM but is not a readable DICOM file (no SeriesInstanceUID: cut short or "
                "damaged); leaving it out would read the series without it",
                path=path,
                element=file.name,
            )
    return series


def _series_headers(path: Path, series_uid: str | None) -> list:
    """(file, header) of every slice of the wanted series."""
    if path.is_dir():
        folder, wanted = path, series_uid
    elif path.is_file():
        folder, wanted = path.parent, series_uid
        given = _header(path, path, must_be_dicom=True)
        if wanted is None:
            wanted = given.get("SeriesInstanceUID")
            if wanted is None:
                raise VolVizError("has no SeriesInstanceUID", path=path, element=path.name)
    else:
        raise VolVizError("file not found", path=path)
    series = _series_of_folder(folder, path)
    if wanted is None:
        if len(series) > 1:
            found = "; ".join(summary.describe() for summary in _summaries(series))
            raise VolVizError(
                f"holds {len(series)} DICOM series: {found}; choose one with --series-uid UID (series_uid), "
                "or give one file of the series",
                path=path,
                element="series",
            )
        wanted = next(iter(series), None)
    if wanted not in series:
        known = "; ".join(summary.describe() for summary in _summaries(series))
        raise VolVizError(
            f"holds no DICOM slices of series {wanted} (it holds: {known})"
            if wanted and known
            else f"holds no DICOM slices of series {wanted}"
            if wanted
            else "holds no DICOM slices",
            path=path,
            element="series",
        )
    return _one_file_an_instance(series[wanted], path)


def _one_file_an_instance(slices: list, path: Path) -> list:
    """``slices`` with each SOPInstanceUID once: the given file where it is one of them,
    else the first by name (slices without the UID are kept as they are)."""
    chosen: dict = {}
    for file, header in slices:
        uid = header.get("SOPInstanceUID")
        if uid is None:
            chosen[("file", file)] = (file, header)
        elif str(uid) not in chosen or file == path:
            chosen[str(uid)] = (file, header)
    return sorted(chosen.values(), key=lambda pair: pair[0].name)


def _floats(header, keyword: str, count: int, file: Path, path: Path) -> np.ndarray:
    """(count,) float64 values of a multi-valued DS attribute, or an error naming the file."""
    try:
        values = np.asarray([float(v) for v in np.atleast_1d(header.get(keyword))], dtype=np.float64)
    except (TypeError, ValueError):
        values = np.empty(0)
    if values.shape != (count,) or not np.all(np.isfinite(values)):
        raise VolVizError(f"{keyword} {header.get(keyword)!r} is not {count} numbers", path=path, element=file.name)
    return values


def plain_numbers(values) -> str:
    """Numbers as a message shows them: ``(1, 0, -0.5)``, never numpy reprs (``np.float64(1.0)``)
    and without negative zeros."""
    return "(" + ", ".join(f"{float(v) + 0.0:g}" for v in np.atleast_1d(values)) + ")"


def _optional_float(header, keyword: str, default: float, file: Path, path: Path) -> float:
    """A single-valued numeric attribute, ``default`` when absent or empty."""
    if header.get(keyword) in (None, ""):
        return default
    return float(_floats(header, keyword, 1, file, path)[0])


# A series whose slices lie in several orientations, each with at most this many slices, is a
# localizer (a scout: one slice or a few in each of the three planes, to plan the real scan).
LOCALIZER_SLICES = 3


def _refuse_several_orientations(slices, path: Path) -> None:
    """Refuse a series whose slices do not all share one ImageOrientationPatient, saying what it
    is (a localizer: a few slices in each of several planes), each orientation as its row and
    column directions, and what can be read of it instead."""
    groups: list[tuple[np.ndarray, list[str]]] = []
    for file, header in slices:
        orientation = _floats(header, "ImageOrientationPatient", 6, file, path)
        for known, names in groups:
            if np.allclose(orientation, known, rtol=0, atol=GEOMETRY_TOLERANCE):
                names.append(file.name)
                break
        else:
            groups.append((orientation, [file.name]))
    if len(groups) < 2:
        return
    what = (
        f"a localizer: {len(slices)} slices in {len(groups)} orientations"
        if all(len(names) <= LOCALIZER_SLICES for _, names in groups)
        else f"{len(slices)} slices in {len(groups)} orientations, not one stack of parallel slices"
    )
    shown = "; ".join(
        f"{', '.join(names[:3])}{' ...' if len(names) > 3 else ''}: rows along {plain_numbers(o[:3])}, "
        f"columns along {plain_numbers(o[3:])}"
        for o, names in groups
    )
    raise VolVizError(
        f"is {what} ({shown}). VolViz reads a series of parallel slices as one volume: import one slice "
        "on its own, each as a plane (copy its file into a folder of its own and import that file), or choose "
        "another series of the folder with --series-uid UID (the Import DICOM dialog's Series)",
        path=path,
        element="ImageOrientationPatient",
    )


def _checked_geometry(slices, path: Path):
    """Slices sorted along the normal, their (n, 3) positions, and the row cosines, column cosines,
    normal and [dr, dc] pixel spacing that all share."""
    for file, header in slices:
        missing = [k for k in REQUIRED_KEYWORDS if header.get(k) is None]
        if missing:
            raise VolVizError(f"has no {', '.join(missing)}", path=path, element=file.name)
        if frame_count(header, file, path) > 1:
            raise VolVizError(
                "is a multi-frame image in a series of slices: give the file itself", path=path, element=file.name
            )
        if int(header.get("SamplesPerPixel", 1)) != 1:
            raise VolVizError(
                f"has {header.SamplesPerPixel} samples per pixel; expected greyscale", path=path, element=file.name
            )
    first_file, first = slices[0]
    orientation = _floats(first, "ImageOrientationPatient", 6, first_file, path)
    spacing = _floats(first, "PixelSpacing", 2, first_file, path)
    if np.any(spacing <= 0):
        raise VolVizError(f"PixelSpacing {plain_numbers(spacing)} must be > 0", path=path, element=first_file.name)
    _refuse_several_orientations(slices, path)
    for file, header in slices[1:]:
        if (header.Rows, header.Columns) != (first.Rows, first.Columns):
            raise VolVizError(
                f"is {header.Columns}x{header.Rows} pixels, but {first_file.name} is {first.Columns}x{first.Rows}",
                path=path,
                element=file.name,
            )
        other = _floats(header, "PixelSpacing", 2, file, path)
        if not np.allclose(other, spacing, rtol=GEOMETRY_TOLERANCE, atol=0):
            raise VolVizError(
                f"PixelSpacing {plain_numbers(other)} differs from {first_file.name}'s {plain_numbers(spacing)}",
                path=path,
                element=file.name,
            )
    row_cosines, column_cosines = orientation[:3], orientation[3:]
    normal = np.cross(row_cosines, column_cosines)
    if not np.isclose(np.linalg.norm(normal), 1.0, rtol=0, atol=1e-3):
        raise VolVizError(
            f"ImageOrientationPatient {plain_numbers(orientation)} is not two orthonormal directions",
            path=path,
            element=first_file.name,
        )
    positions = np.array([_floats(h, "ImagePositionPatient", 3, f, path) for f, h in slices])
    # Sort by distance along the slice normal.
    order = np.argsort(positions @ normal, kind="stable")
    return [slices[n] for n in order], positions[order], row_cosines, column_cosines, normal, spacing


def _slice_step(labels, positions: np.ndarray, normal: np.ndarray, path: Path, single_step: float) -> np.ndarray:
    """World (LPS) step from one sorted slice (or frame) to the next, checked to be uniform;
    ``labels`` name them in messages, ``single_step`` is the step of a lone slice."""
    if len(labels) == 1:
        return normal * single_step
    steps = np.diff(positions @ normal)
    for n, step in enumerate(steps):
        if step <= 0:
            raise VolVizError(f"lies at the same position as {labels[n]}", path=path, element=labels[n + 1])
    median = float(np.median(steps))
    for n, step in enumerate(steps):
        if abs(step - median) > SLICE_STEP_TOLERANCE * median:
            raise VolVizError(
                f"is {step:g} mm from the previous slice {labels[n]}, but the median step is "
                f"{median:g} mm: the slices are not evenly spaced (a missing slice?)",
                path=path,
                element=labels[n + 1],
            )
    return (positions[-1] - positions[0]) / (len(labels) - 1)


def _lone_slice_step(header, file: Path, path: Path) -> float:
    thickness = _optional_float(header, "SliceThickness", 1.0, file, path)
    return _optional_float(header, "SpacingBetweenSlices", thickness, file, path)


def frame_count(header, file: Path, path: Path) -> int:
    """NumberOfFrames (1 when absent), or an error naming the file when it is not a count."""
    value = header.get("NumberOfFrames", 1)
    try:
        count = int(value if value not in (None, "") else 1)
    except (TypeError, ValueError):
        raise VolVizError(f"NumberOfFrames {value!r} is not a number", path=path, element=file.name) from None
    if count < 1:
        raise VolVizError(f"NumberOfFrames {count} must be >= 1", path=path, element=file.name)
    return count


def stored_dtype(header):
    """The stored pixels' dtype (BitsAllocated 8, 16 or 32 and PixelRepresentation), or
    None where the header does not say it plainly (the allocation check then counts the
    float32 volume alone)."""
    try:
        bits = int(header.get("BitsAllocated", 16) or 16)
        signed = int(header.get("PixelRepresentation", 0) or 0) == 1
    except (TypeError, ValueError):
        return None
    return np.dtype(f"{'i' if signed else 'u'}{bits // 8}") if bits in (8, 16, 32) else None


def _check_pixel_data_within_file(dataset, path: Path, element: str) -> None:
    """Refuse a PixelData whose declared length runs past the end of its file: pydicom reads
    what the file holds of it (and warns), so a header lying about it, or a file cut inside
    it, would read as whatever bytes are there. Checked on the element as read (its length
    and where its value starts), before it is converted."""
    raw = dataset.get_item("PixelData") if "PixelData" in dataset else None
    length, start = getattr(raw, "length", None), getattr(raw, "value_tell", None)
    filename = getattr(dataset, "filename", None)
    if length is None or start is None or length == UNDEFINED_LENGTH or not isinstance(filename, str | Path):
        return
    size = Path(filename).stat().st_size
    if start + length > size:
        raise VolVizError(
            f"its PixelData declares {length} bytes from byte {start}, but the file holds {size - start} after "
            "it: its length lies, or the file is cut short",
            path=path,
            element=element,
        )


def check_pixel_length(dataset, frames: int, rows: int, columns: int, path: Path, element: str) -> None:
    """Native (uncompressed) pixel data must hold every pixel its header describes: a cut
    file is refused, not padded (pydicom reads what is there)."""
    _check_pixel_data_within_file(dataset, path, element)
    meta = getattr(dataset, "file_meta", None) or {}
    syntax = meta.get("TransferSyntaxUID")
    if "PixelData" not in dataset or (syntax is not None and syntax.is_compressed):
        return
    samples = int(dataset.get("SamplesPerPixel", 1) or 1)
    bits = int(dataset.get("BitsAllocated", 16) or 16)
    needed = frames * rows * columns * samples * bits // 8
    held = len(dataset.PixelData)
    if held < needed:
        raise VolVizError(
            f"the pixel data holds {held} bytes, its header needs {needed} ({frames} frame(s) of {rows} x "
            f"{columns}, {samples} sample(s) of {bits} bits): the file is cut short",
            path=path,
            element=element,
        )


def _pixels(file: Path, path: Path, rows: int, columns: int) -> tuple[np.ndarray, float, float]:
    """(rows, columns) stored pixels of one slice, its slope and intercept."""
    import pydicom

    try:
        dataset = pydicom.dcmread(file)
    except (OSError, ValueError, EOFError, KeyError, TypeError) as err:
        raise VolVizError(f"unreadable DICOM file ({err})", path=path, element=file.name) from None
    check_pixel_length(dataset, 1, rows, columns, path, file.name)
    try:
        pixels = dataset.pixel_array
    except (AttributeError, ValueError, RuntimeError, NotImplementedError, OSError, EOFError, KeyError) as err:
        syntax = (getattr(dataset, "file_meta", None) or {}).get("TransferSyntaxUID")
        detail = f", transfer syntax {syntax.name}" if syntax is not None else ""
        raise VolVizError(f"cannot read the pixel data ({err}{detail})", path=path, element=file.name) from None
    if pixels.shape != (rows, columns):
        raise VolVizError(
            f"pixel data has shape {pixels.shape}, the header says {rows} rows x {columns} columns",
            path=path,
            element=file.name,
        )
    check_dtype(pixels.dtype, path, file.name)
    slope = _optional_float(dataset, "RescaleSlope", 1.0, file, path)
    intercept = _optional_float(dataset, "RescaleIntercept", 0.0, file, path)
    if slope == 0:
        raise VolVizError("RescaleSlope is 0", path=path, element=file.name)
    return pixels, slope, intercept


def _ras_affine(row_cosines, column_cosines, spacing, step, first_position) -> np.ndarray:
    """The 4x4 index (column, row, slice) to RAS millimetres of a stack of DICOM images: the
    row and column cosines (3,) times PixelSpacing (row spacing, column spacing), the slice
    step (3,) and the first slice's ImagePositionPatient, in LPS, then negated to RAS."""
    affine = np.eye(4)
    affine[:3, 0] = np.asarray(row_cosines) * spacing[1]
    affine[:3, 1] = np.asarray(column_cosines) * spacing[0]
    affine[:3, 2] = step
    affine[:3, 3] = first_position
    return LPS_TO_RAS @ affine


def read_dicom_series(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
    series_uid: str | None = None,
) -> list:
    """One Volume from a DICOM series, given one of its files or their folder, or from one
    multi-frame file (enhanced CT/MR, RT dose: ``read_multiframe``)."""
    path = Path(path)
    if path.is_file():
        header = _header(path, path, must_be_dicom=True)
        if frame_count(header, path, path) > 1:
            return read_multiframe(path, header, placement=placement, field_name=field_name, nonfinite=nonfinite)
    slices = _series_headers(path, series_uid)
    slices, positions, row_cosines, column_cosines, normal, spacing = _checked_geometry(slices, path)
    first_file, first = slices[0]
    step = _slice_step([f.name for f, _ in slices], positions, normal, path, _lone_slice_step(first, first_file, path))
    rows, columns = int(first.Rows), int(first.Columns)
    is_ct = str(first.get("Modality", "")).upper() == "CT"
    name = field_name or ("HU" if is_ct else (path.name if path.is_dir() else path.stem))
    shape = (columns, rows, len(slices))
    check_allocation(shape, path, name, dtype=stored_dtype(first))  # rescaled slice by slice
    data = np.empty(shape, dtype=np.float32)
    for k, (file, _) in enumerate(slices):
        pixels, slope, intercept = _pixels(file, path, rows, columns)
        # Stored value to modality value (HU for CT), in float64, then [row, column] to [i, j] = [column, row].
        data[:, :, k] = (pixels.astype(np.float64) * slope + intercept).T
    return [
        placed_volume(
            data,
            placement,
            _ras_affine(row_cosines, column_cosines, spacing, step, positions[0]),
            "mm",
            path=path,
            field_name=name,
            nonfinite=nonfinite,
            units="HU" if is_ct else "",
        )
    ]


def _item(sequence_owner, keyword: str):
    """The first item of a sequence attribute, or None."""
    sequence = sequence_owner.get(keyword) if sequence_owner is not None else None
    return sequence[0] if sequence else None


def _functional(header, frame: int, group: str):
    """A functional group macro of one frame of an enhanced image: the frame's own
    (PerFrameFunctionalGroupsSequence) or the shared one, or None."""
    per_frame = header.get("PerFrameFunctionalGroupsSequence")
    if per_frame is not None and frame < len(per_frame):
        found = _item(per_frame[frame], group)
        if found is not None:
            return found
    return _item(_item(header, "SharedFunctionalGroupsSequence"), group)


def _frame_geometry(header, path: Path, frames: int):
    """(frame positions (n, 3) LPS mm, orientation (6,), pixel spacing [dr, dc], per-frame
    (slope, intercept)) of a multi-frame file: an enhanced image's functional groups, or an
    RT dose's ImagePositionPatient moved by each GridFrameOffsetVector entry along the normal."""
    if header.get("PerFrameFunctionalGroupsSequence") is not None:
        positions, rescale = [], []
        orientation = spacing = None
        for k in range(frames):
            plane = _functional(header, k, "PlanePositionSequence")
            oriented = _functional(header, k, "PlaneOrientationSequence")
            measures = _functional(header, k, "PixelMeasuresSequence")
            if plane is None or oriented is None or measures is None:
                raise VolVizError(
                    "has no plane position, orientation or pixel measures for it", path=path, element=f"frame {k}"
                )
            positions.append(_floats(plane, "ImagePositionPatient", 3, Path(f"frame {k}"), path))
            this = _floats(oriented, "ImageOrientationPatient", 6, Path(f"frame {k}"), path)
            pitch = _floats(measures, "PixelSpacing", 2, Path(f"frame {k}"), path)
            if orientation is None:
                orientation, spacing = this, pitch
            elif not (
                np.allclose(this, orientation, rtol=0, atol=GEOMETRY_TOLERANCE)
                and np.allclose(pitch, spacing, rtol=GEOMETRY_TOLERANCE, atol=0)
            ):
                raise VolVizError(
                    "has another orientation or pixel spacing than frame 0", path=path, element=f"frame {k}"
                )
            transform = _functional(header, k, "PixelValueTransformationSequence")
            rescale.append(
                (
                    _optional_float(transform, "RescaleSlope", 1.0, Path(f"frame {k}"), path) if transform else 1.0,
                    _optional_float(transform, "RescaleIntercept", 0.0, Path(f"frame {k}"), path) if transform else 0.0,
                )
            )
        return np.array(positions), orientation, spacing, rescale
    missing = [k for k in ("ImagePositionPatient", "ImageOrientationPatient", "PixelSpacing") if header.get(k) is None]
    if missing or header.get("GridFrameOffsetVector") is None:
        raise VolVizError(
            f"is a multi-frame image without {', '.join(missing) or 'GridFrameOffsetVector'}: neither an enhanced "
            "image (functional groups) nor an RT dose grid, so its frames have no place",
            path=path,
            element=path.name,
        )
    orientation = _floats(header, "ImageOrientationPatient", 6, path, path)
    spacing = _floats(header, "PixelSpacing", 2, path, path)
    offsets = _floats(header, "GridFrameOffsetVector", frames, path, path)
    origin = _floats(header, "ImagePositionPatient", 3, path, path)
    normal = np.cross(orientation[:3], orientation[3:])
    # Offsets relative to the first frame (the first is 0) or absolute along the normal: either
    # way frame k lies (o_k - o_0) along the normal from ImagePositionPatient.
    positions = origin + np.outer(offsets - offsets[0], normal)
    scaling = _optional_float(header, "DoseGridScaling", 1.0, path, path)
    return positions, orientation, spacing, [(scaling, 0.0)] * frames


def read_multiframe(path, header, *, placement: Placement = FROM_FILE, field_name=None, nonfinite="refuse") -> list:
    """One Volume from a multi-frame DICOM file: an enhanced CT/MR image (each frame placed by
    its functional groups, rescaled by its pixel value transformation) or an RT dose grid
    (frames at ImagePositionPatient plus GridFrameOffsetVector along the normal, values times
    DoseGridScaling, in DoseUnits). Frames are sorted along the normal and must be evenly
    spaced; the placement is the series reader's (LPS millimetres to RAS metres)."""
    import pydicom

    path = Path(path)
    frames = frame_count(header, path, path)
    rows, columns = int(header.get("Rows", 0) or 0), int(header.get("Columns", 0) or 0)
    if int(header.get("SamplesPerPixel", 1)) != 1:
        raise VolVizError(f"has {header.SamplesPerPixel} samples per pixel; expected greyscale", path=path)
    # All frames at once: the file's pixel bytes and the array decoded from them.
    check_allocation((columns, rows, frames), path, path.name, dtype=stored_dtype(header), compressed=True)
    positions, orientation, spacing, rescale = _frame_geometry(header, path, frames)
    if np.any(spacing <= 0):
        raise VolVizError(f"PixelSpacing {plain_numbers(spacing)} must be > 0", path=path, element=path.name)
    normal = np.cross(orientation[:3], orientation[3:])
    if not np.isclose(np.linalg.norm(normal), 1.0, rtol=0, atol=1e-3):
        raise VolVizError(f"ImageOrientationPatient {plain_numbers(orientation)} is not orthonormal", path=path)
    order = np.argsort(positions @ normal, kind="stable")
    labels = [f"frame {k}" for k in order]
    step = _slice_step(labels, positions[order], normal, path, _lone_slice_step(header, path, path))
    try:
        dataset = pydicom.dcmread(path)
        check_pixel_length(dataset, frames, rows, columns, path, path.name)
        pixels = dataset.pixel_array
    except (AttributeError, ValueError, RuntimeError, NotImplementedError, OSError, EOFError, KeyError) as err:
        raise VolVizError(f"cannot read the pixel data ({err})", path=path, element=path.name) from None
    if pixels.shape != (frames, rows, columns):
        raise VolVizError(
            f"pixel data has shape {pixels.shape}, the header says {frames} frames of {rows} x {columns}",
            path=path,
            element=path.name,
        )
    check_dtype(pixels.dtype, path, path.name)
    data = np.empty((columns, rows, frames), dtype=np.float32)
    for k, frame in enumerate(order):
        slope, intercept = rescale[frame]
        data[:, :, k] = (pixels[frame].astype(np.float64) * slope + intercept).T
    modality = str(header.get("Modality", "")).upper()
    units = {"CT": "HU", "RTDOSE": str(header.get("DoseUnits", "") or "")}.get(modality, "")
    name = field_name or {"CT": "HU", "RTDOSE": "dose"}.get(modality, path.stem)
    return [
        placed_volume(
            data,
            placement,
            _ras_affine(orientation[:3], orientation[3:], spacing, step, positions[order[0]]),
            "mm",
            path=path,
            field_name=name,
            nonfinite=nonfinite,
            units=units,
        )
    ]
