"""OME-Zarr images (OME-NGFF 0.1-0.5: microscopy's chunked, multiscale format) through the
``zarr`` package.

An OME-Zarr image is a folder (``NAME.ome.zarr``, ``NAME.zarr``; or its metadata file, as a
file browser picks it): a Zarr group whose
attributes hold ``multiscales`` (NGFF 0.4 and before, Zarr v2: ``.zattrs``; NGFF 0.5, Zarr v3:
under ``ome`` in ``zarr.json``), the same image at several resolutions, finest first. Its
``axes`` name the array's dimensions (2 to 5 of time, channel and space, as names with a
``type`` and a ``unit`` from 0.4, as bare names before); VolViz reads the three space axes
of one level (``level``, 0 = the finest), one Volume per channel (named by the ``omero``
metadata's channel labels where it has them, coloured by its channel colours: hex RGB,
``Volume.channel_color``), of time step ``time_step``.

Placement: the level's ``coordinateTransformations`` (a ``scale``, optionally a
``translation``, then the multiscale's own, applied after), in each space axis' unit
(``micrometer`` and NGFF's other length units, in metres; none: the file's units are
taken as metres, as other readers do). Voxel [i, j, k] is (x, y, z) with rows counted
upwards, as VolViz's image stacks are (``image_stacks``): row 0, the top of the picture, is
the top of the volume, in the same box the transformations give.

Validation: the metadata is checked before any chunk is read (three space axes; the level
exists, listed with the others' shapes when it does not; scales finite and > 0); the level's
size against the memory before it is read, naming a coarser level that would fit; zarr's
own failures (a missing or damaged chunk, a codec it lacks) become errors naming the file.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import VolVizError
from .arrays import channel_volumes, srgb_channel_color
from .input_checks import check_allocation, check_dtype, check_time_step, read_peak_bytes
from .placement import FROM_FILE, LENGTH_UNITS, Placement


@contextmanager
def _errors(path: Path, element: str):
    """zarr's and numcodecs' failures (missing chunks, bad JSON, unknown codecs) as VolVizError."""
    try:
        yield
    except VolVizError:
        raise
    except Exception as err:  # zarr raises its own types and any codec's
        reason = f"unreadable OME-Zarr data ({type(err).__name__}: {err})"
        raise VolVizError(reason, path=path, element=element) from None


def _multiscale(group, path: Path) -> dict:
    attrs = group.attrs.asdict()
    multiscales = attrs.get("multiscales", attrs.get("ome", {}).get("multiscales"))
    if not isinstance(multiscales, list) or not multiscales or not isinstance(multiscales[0], dict):
        raise VolVizError("is a Zarr group without OME 'multiscales' metadata", path=path, element="multiscales")
    return multiscales[0]


def _omero(group) -> dict:
    attrs = group.attrs.asdict()
    omero = attrs.get("omero", attrs.get("ome", {}).get("omero", {}))
    return omero if isinstance(omero, dict) else {}


def _axes(multiscale: dict, ndim: int, path: Path) -> list[dict]:
    """The axes as dicts {name, type, unit}; NGFF before 0.4 names them only (or not at all: 5D tczyx)."""
    axes = multiscale.get("axes", ["t", "c", "z", "y", "x"][-ndim:])
    kinds = {"t": "time", "c": "channel", "z": "space", "y": "space", "x": "space"}
    out = []
    for axis in axes:
        if isinstance(axis, str):
            axis = {"name": axis, "type": kinds.get(axis.lower(), "")}
        if not isinstance(axis, dict) or "name" not in axis:
            raise VolVizError(f"axes must name each dimension, got {axes!r}", path=path, element="axes")
        out.append(axis)
    if len(out) != ndim:
        raise VolVizError(f"{len(out)} axes for an array of {ndim} dimensions", path=path, element="axes")
    spatial = [a for a in out if a.get("type") == "space"]
    if len(spatial) != 3:
        names = "".join(str(a["name"]) for a in out)
        reason = f"expected three space axes (z, y, x), got axes {names!r}: a 2D image is not a volume"
        raise VolVizError(reason, path=path, element="axes")
    return out


def _transform(transforms, ndim: int, path: Path, element: str) -> tuple[np.ndarray, np.ndarray]:
    """(scale, translation) per dimension of a list of NGFF coordinate transformations."""
    scale, translation = np.ones(ndim), np.zeros(ndim)
    for t in transforms or []:
        kind = t.get("type") if isinstance(t, dict) else None
        if kind == "identity":
            continue
        values = t.get(kind) if kind in ("scale", "translation") else None
        if values is None or len(values) != ndim:
            raise VolVizError(f"unsupported coordinate transformation {t!r}", path=path, element=element)
        values = np.asarray(values, dtype=np.float64)
        if not np.all(np.isfinite(values)) or (kind == "scale" and np.any(values <= 0)):
            reason = f"{kind} must be finite (and > 0 for a scale), got {values.tolist()}"
            raise VolVizError(reason, path=path, element=element)
        if kind == "scale":
            scale, translation = scale * values, translation * values
        else:
            translation = translation + values
    return scale, translation


def _unit(axes_space: list[dict], path: Path) -> str:
    """The space axes' common length unit ("": none stated)."""
    units = {str(a.get("unit", "")).lower() for a in axes_space}
    if len(units) != 1:
        raise VolVizError(f"space axes in different units {sorted(units)}", path=path, element="axes")
    unit = units.pop()
    if unit and unit not in LENGTH_UNITS:
        raise VolVizError(f"unknown length unit {unit!r}", path=path, element="axes")
    return unit


# The files a Zarr group's folder holds its metadata in (v2: .zgroup, .zattrs; v3: zarr.json):
# picking one in a file browser means the image folder around it.
METADATA_FILES = (".zattrs", ".zgroup", "zarr.json")


def image_folder(path) -> Path:
    """The OME-Zarr image folder ``path`` is, or whose metadata file it is."""
    path = Path(path)
    return path.parent if path.name in METADATA_FILES and path.parent.name.endswith(".zarr") else path


def levels_of(path) -> list[tuple[int, ...]]:
    """The shapes of an OME-Zarr image's levels, finest first (``info``)."""
    import zarr

    path = image_folder(path)
    with _errors(path, "multiscales"):
        group = zarr.open_group(str(path), mode="r")
        multiscale = _multiscale(group, path)
        return [tuple(int(n) for n in group[d["path"]].shape) for d in multiscale.get("datasets", [])]


def time_steps_of(path) -> int:
    """The time axis' length of an OME-Zarr image's finest level (1 without one, or for a folder
    zarr cannot open)."""
    import zarr

    path = image_folder(path)
    try:
        group = zarr.open_group(str(path), mode="r")
        multiscale = _multiscale(group, path)
        shape = group[multiscale["datasets"][0]["path"]].shape
        axes = _axes(multiscale, len(shape), path)
    except Exception:  # not readable: the import says why
        return 1
    return int(np.prod([n for n, a in zip(shape, axes, strict=True) if a.get("type") == "time"], dtype=np.int64))


def read_ome_zarr(
    path,
    *,
    placement: Placement = FROM_FILE,
    field_name: str | None = None,
    nonfinite: str = "refuse",
    time_step: int = 0,
    level: int = 0,
) -> list:
    """Volumes (one per channel) of one level and time step of an OME-Zarr image."""
    import zarr

    path = image_folder(path)
    if not path.is_dir():
        raise VolVizError("not found (an OME-Zarr image is a folder)", path=path)
    name = field_name or path.name.removesuffix(".zarr").removesuffix(".ome")
    with _errors(path, "multiscales"):
        group = zarr.open_group(str(path), mode="r")
        multiscale = _multiscale(group, path)
        datasets = multiscale.get("datasets", [])
        if not datasets:
            raise VolVizError("multiscales lists no datasets", path=path, element="multiscales")
        arrays = [group[d["path"]] for d in datasets]
    shapes = [tuple(int(n) for n in a.shape) for a in arrays]
    if not 0 <= int(level) < len(arrays):
        listed = ", ".join(f"{k}: {s}" for k, s in enumerate(shapes))
        raise VolVizError(f"has no level {level} (levels {listed})", path=path, element="level")
    level = int(level)
    array, ndim = arrays[level], len(shapes[level])
    axes = _axes(multiscale, ndim, path)
    types = [a.get("type") for a in axes]
    space = [i for i, t in enumerate(types) if t == "space"]
    steps = int(np.prod([shapes[level][i] for i, t in enumerate(types) if t == "time"], dtype=np.int64))
    time_step = check_time_step(time_step, steps, path)
    channel_axis = next((i for i, t in enumerate(types) if t == "channel"), None)
    channels = shapes[level][channel_axis] if channel_axis is not None else 1
    zyx = [shapes[level][i] for i in space]
    check_dtype(array.dtype, path, name)
    peak = _read_peak_bytes(array, types)
    try:
        check_allocation((zyx[2], zyx[1], zyx[0] * channels), path, f"level {level}", peak, dtype=array.dtype)
    except VolVizError as err:
        coarser = [k for k in range(level + 1, len(shapes)) if _fits(shapes[k], space, channels, peak)]
        hint = f"; level {coarser[0]} {shapes[coarser[0]]} fits (--level {coarser[0]})" if coarser else ""
        raise VolVizError(err.reason + hint, path=path, element=err.element) from None
    scale, translation = _transform(datasets[level].get("coordinateTransformations"), ndim, path, f"level {level}")
    outer_scale, outer_translation = _transform(multiscale.get("coordinateTransformations"), ndim, path, "multiscales")
    scale, translation = scale * outer_scale, translation * outer_scale + outer_translation
    index = tuple(
        time_step if t == "time" else slice(None) if t in ("space", "channel") else 0 for t in types
    )  # an axis of another type (a custom one) is read at 0
    _check_blosc_chunks(array, path, f"level {level}")
    with _errors(path, f"level {level}"):
        block = np.asarray(array[index])
    kept = [i for i, t in enumerate(types) if t in ("space", "channel")]
    order = ([kept.index(channel_axis)] if channel_axis is not None else []) + [kept.index(i) for i in space]
    block = np.transpose(block, order)
    if channel_axis is None:
        block = block[None]
    unit = _unit([axes[i] for i in space], path)
    sz, sy, sx = (scale[i] for i in space)
    tz, ty, tx = (translation[i] for i in space)
    file_affine = np.diag([sx, sy, sz, 1.0])
    file_affine[:3, 3] = (tx, ty, tz)
    labels = _omero(group).get("channels", [])
    names = [
        f"{name}_{labels[c]['label']}" if c < len(labels) and isinstance(labels[c], dict) and labels[c].get("label")
        else f"{name}_c{c}"
        for c in range(channels)
    ] if channels > 1 else [name]  # fmt: skip
    entries = [labels[c] if c < len(labels) and isinstance(labels[c], dict) else {} for c in range(channels)]
    colors = [_hex_color(entry.get("color")) for entry in entries]
    return channel_volumes(  # (c, z, y, x), row 0 at the top, as a microscope's TIFF
        block,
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


def _hex_color(text) -> tuple | None:
    """An omero channel's ``color`` (hex RGB, "0000FF"; a leading "#" allowed) as linear RGB;
    None where it is not one."""
    digits = str(text or "").strip().removeprefix("#")
    if len(digits) != 6:
        return None
    try:
        rgb = [int(digits[k : k + 2], 16) for k in (0, 2, 4)]
    except ValueError:
        return None
    return srgb_channel_color(rgb)


ZARR_METADATA = (".zarray", ".zattrs", ".zgroup", ".zmetadata", "zarr.json")


def _check_blosc_chunks(array, path: Path, element: str) -> None:
    """Refuse a Blosc-compressed level whose chunk files are not the size their Blosc header
    (16 bytes: version, flags, type size, then the decoded, block and compressed sizes as
    little-endian uint32) says: Blosc decodes a chunk cut short by reading past its end, into
    other values. Checked on the files of a local store, before zarr reads them."""
    import struct

    compressors = getattr(array, "compressors", None) or ()
    root = getattr(getattr(array, "store", None), "root", None)
    if root is None or not any("blosc" in type(c).__name__.lower() for c in compressors):
        return
    filtered = bool(getattr(array, "filters", None))
    chunk = int(np.prod(array.chunks, dtype=np.int64)) * np.dtype(array.dtype).itemsize
    folder = Path(str(root)) / str(array.path)
    for file in sorted(folder.rglob("*")):
        if not file.is_file() or file.name in ZARR_METADATA:
            continue
        size = file.stat().st_size
        with open(file, "rb") as handle:
            head = handle.read(16)
        decoded, _, stored = struct.unpack_from("<III", head, 4) if len(head) == 16 else (None, None, None)
        if stored != size or (not filtered and decoded != chunk):
            name = file.relative_to(path).as_posix() if file.is_relative_to(path) else file.name
            said = "no Blosc header" if stored is None else f"its Blosc header says {stored} (of {decoded} decoded)"
            raise VolVizError(
                f"unreadable OME-Zarr data: chunk {name} holds {size} bytes, {said}; a chunk is {chunk} bytes "
                "decoded: cut short or damaged",
                path=path,
                element=element,
            )


# What zarr holds for each chunk it reads beside the chunk's values (its request, buffers and
# codec pipeline), in bytes: an upper bound, with margin, of what tests/cli/test_memory_refusal.py
# sees with 240-voxel chunks (docs/benchmarks.md, "How cost grows", has the number).
CHUNK_OVERHEAD_BYTES = 8192


def _read_peak_bytes(array, types) -> int:
    """Bytes a voxel (and channel) a level's read peaks at: the values decompressed chunk by
    chunk into the level's array (``read_peak_bytes`` of its dtype), and zarr's own per
    chunk, spread over the voxels a chunk holds of the space and channel axes read."""
    chunks = getattr(array, "chunks", None)
    per_chunk = 0
    if chunks is not None and len(chunks) == len(types):
        voxels = int(np.prod([c for c, t in zip(chunks, types, strict=True) if t in ("space", "channel")]))
        per_chunk = -(-CHUNK_OVERHEAD_BYTES // max(voxels, 1))
    return read_peak_bytes(array.dtype) + per_chunk


def _fits(shape, space, channels, bytes_per_voxel: int) -> bool:
    from ..memory_budget import available_memory_bytes

    voxels = int(np.prod([shape[i] for i in space], dtype=np.int64)) * channels
    return voxels * bytes_per_voxel <= available_memory_bytes()
