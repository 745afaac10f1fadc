"""The playback cache: each decoded movie step kept on disk in the form the preview uploads.

A volume movie's steps are OpenVDB files, the interchange format Cycles renders and other
tools read. Decoding one for the preview (OpenVDB's read of its blosc-compressed grid, the
dense copy, the fit to the GPU, the empty-space brick ranges) took 0.19 s at 256^3 here; the
same voxels read back from a raw ``.npy`` of float32 in C order take 0.012 s (one ``read``
into the array, the GIL released), so a movie longer than memory streams from this cache.
Measured on the same step (``benchmarks/playback_benchmark.py``): half floats on disk
halve the file but numpy's float16 -> float32 conversion takes 0.06 s, five times the raw
read; the cache stores float32 by default, half floats as an option (``PRECISIONS``).

Layout, beside the VDBs in ``.volviz-playback/`` (or, where that folder cannot be written,
under the user's cache folder, by a digest of the VDB folder's path): per (VDB, field,
texture limit) ``NAME.FIELD.LIMIT.npy`` (the voxels the preview uploads, at the level the
GPU holds) and ``NAME.FIELD.LIMIT.meta.npz`` (the affine, field, units, level, the brick
ranges, and the VDB's size, modification time and inode the entry was made from). The meta file
is written last, both through a temporary name and a rename, so an entry without its meta
is ignored; an entry whose VDB changed since (size, mtime or inode), or whose voxel file is short,
unreadable or of the wrong shape, is a miss, made again from the VDB.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .volume import Volume

FOLDER = ".volviz-playback"
FORMAT = 1
# Voxels on disk: float32 (bit for bit the decoded step) or half floats (relative error at
# most 2^-11 in the normal range; absolute 2^-25 below it; values past half's range are
# stored as float32 whatever asked).
PRECISIONS = ("float32", "half")
HALF_MAX = 65504.0
HALF_RELATIVE_ERROR = 2.0**-11
HALF_ABSOLUTE_ERROR = 2.0**-25


@dataclass(frozen=True)
class CachedStep:
    volume: Volume
    level: int
    brick_ranges: tuple


def volviz_cache_folder(name: str) -> Path:
    """VolViz's cache folder ``name``: under ``$VOLVIZ_CACHE_DIR`` where that is set (the
    tests' own folder), else under the user's cache folder's ``volviz``."""
    if os.environ.get("VOLVIZ_CACHE_DIR"):
        return Path(os.environ["VOLVIZ_CACHE_DIR"]) / name
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "volviz" / name


def folder_for(vdb: Path) -> Path:
    """Where a VDB's entries go: ``.volviz-playback`` beside it when that can be written, else
    the user's cache folder (read-only datasets, shared drives)."""
    beside = vdb.parent / FOLDER
    if os.access(beside if beside.is_dir() else vdb.parent, os.W_OK):
        return beside
    digest = hashlib.sha256(str(vdb.parent.resolve()).encode()).hexdigest()[:16]
    return volviz_cache_folder("playback") / digest


def _stem(vdb: Path, field: str | None, limit: int) -> str:
    return f"{vdb.name}.{field or '_'}.{int(limit)}"


def vdb_signature(vdb: Path) -> tuple[int, int, int]:
    """What says the VDB is the one an entry was made from: its size, modification time and
    inode (a VDB written again through a rename, as VolViz writes them, has a new inode even
    within the clock's tick)."""
    stat = vdb.stat()
    return int(stat.st_size), int(stat.st_mtime_ns), int(stat.st_ino)


def read(vdb, field: str | None, limit: int) -> CachedStep | None:
    """The cached step of ``vdb``'s ``field`` fitted to ``limit``, or None (a miss: none,
    stale or damaged)."""
    vdb = Path(vdb)
    folder, stem = folder_for(vdb), _stem(vdb, field, limit)
    try:
        with np.load(folder / f"{stem}.meta.npz", allow_pickle=False) as meta:
            header = json.loads(str(meta["header"]))
            affine, mins, maxs = meta["affine"], meta["mins"], meta["maxs"]
        if header.get("format") != FORMAT or tuple(header["signature"]) != vdb_signature(vdb):
            return None
        data = np.load(folder / f"{stem}.npy", allow_pickle=False)
    except (OSError, ValueError, KeyError, EOFError):
        return None
    if data.shape != tuple(header["shape"]) or data.dtype.name != header["dtype"]:
        return None
    if data.dtype != np.float32:
        data = data.astype(np.float32)
    volume = Volume(data, affine, field_name=header["field_name"], units=header["units"])
    return CachedStep(volume, int(header["level"]), (mins, maxs))


def write(vdb, field: str | None, limit: int, step: CachedStep, precision: str = "float32") -> Path:
    """Store a decoded step (atomically: voxels, then meta); the voxel file's path."""
    if precision not in PRECISIONS:
        raise ValueError(f"playback cache precision must be one of {PRECISIONS}, got {precision!r}")
    vdb = Path(vdb)
    signature = vdb_signature(vdb)
    folder, stem = folder_for(vdb), _stem(vdb, field, limit)
    folder.mkdir(parents=True, exist_ok=True)
    data = step.volume.data
    if precision == "half" and float(np.max(np.abs(data), initial=0.0)) <= HALF_MAX:
        data = data.astype(np.float16)
    voxels = folder / f"{stem}.npy"
    write_atomically(voxels, lambda handle: np.save(handle, np.ascontiguousarray(data), allow_pickle=False))
    header = {
        "format": FORMAT,
        "signature": list(signature),
        "shape": list(data.shape),
        "dtype": data.dtype.name,
        "field_name": step.volume.field_name,
        "units": step.volume.units,
        "level": int(step.level),
    }
    mins, maxs = step.brick_ranges
    write_atomically(
        folder / f"{stem}.meta.npz",
        lambda handle: np.savez(
            handle, header=np.array(json.dumps(header)), affine=step.volume.index_to_world, mins=mins, maxs=maxs
        ),
    )
    return voxels


def write_atomically(path: Path, save) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as handle:
            save(handle)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
