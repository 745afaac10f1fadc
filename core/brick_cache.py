"""The brick cache: a sparse VDB's stored bricks kept on disk, so it opens again in a moment.

Reading a cloud's bricks out of OpenVDB's tree (``vdb_read.scan_vdb_bricks``: the regions
holding data found, their tiles copied, bricks cut with their aprons) is most of opening it:
12-16 s for a 2048^3 cloud of 41M active voxels here. The same bricks read back from a raw
``.npy`` (memory-mapped: pages come in as the atlas is filled) take a fraction of a second
(``benchmarks/sparse_benchmark.py``).

Layout, under the user's cache folder (``$XDG_CACHE_HOME/volviz/bricks``, or
``$VOLVIZ_CACHE_DIR/bricks``: never beside the user's own files), per (VDB, grid) by a
digest of the VDB's resolved path and the grid's name: ``DIGEST.bricks.npy`` (the stored
bricks, float32) and ``DIGEST.meta.npz`` (their coordinates, the box, affine, background,
names, and the VDB's size, modification time and inode, as the playback cache keeps them).
The meta file is written last, both atomically; an entry whose VDB changed since, or that is
damaged or short, is a miss, made again from the VDB. The folder is kept under
``LIMIT_BYTES``: the entries used longest ago go first.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from .playback_cache import vdb_signature, volviz_cache_folder, write_atomically
from .sparse_volume import STORED, SparseVolume

FORMAT = 1
LIMIT_BYTES = 8 << 30  # the folder's size past which the oldest entries are removed


def root() -> Path:
    return volviz_cache_folder("bricks")


def _stem(vdb: Path, grid: str) -> str:
    return hashlib.sha256(f"{vdb.resolve()}\0{grid}".encode()).hexdigest()[:24]


def read(vdb, grid: str) -> SparseVolume | None:
    """The cached bricks of ``vdb``'s grid ``grid``, or None (a miss: none, stale or damaged)."""
    vdb = Path(vdb)
    stem = root() / _stem(vdb, grid)
    try:
        with np.load(f"{stem}.meta.npz", allow_pickle=False) as meta:
            header = json.loads(str(meta["header"]))
            coords, affine = meta["coords"], meta["affine"]
        if header.get("format") != FORMAT or tuple(header["signature"]) != vdb_signature(vdb):
            return None
        bricks = np.load(f"{stem}.bricks.npy", mmap_mode="r", allow_pickle=False)
        if bricks.dtype != np.float32 or bricks.shape != (len(coords), STORED, STORED, STORED):
            return None
        volume = SparseVolume(
            tuple(header["shape"]),
            affine,
            coords,
            bricks,
            float(header["background"]),
            field_name=header["field_name"],
            units=header["units"],
        )
    except (OSError, ValueError, KeyError, EOFError):
        return None
    try:
        os.utime(f"{stem}.meta.npz")  # used now: the last to go
    except OSError:
        pass  # a cache folder that is read-only now: the entry is still good
    return volume


def write(vdb, grid: str, volume: SparseVolume) -> Path | None:
    """Store a grid's bricks (atomically: bricks, then meta) and keep the folder under its
    limit; the bricks file's path, or None where the cache cannot be written (full disk, no
    permission: the bricks were read all the same)."""
    vdb = Path(vdb)
    folder = root()
    stem = folder / _stem(vdb, grid)
    header = {
        "format": FORMAT,
        "signature": list(vdb_signature(vdb)),
        "shape": list(volume.shape),
        "background": float(volume.background),
        "field_name": volume.field_name,
        "units": volume.units,
    }
    try:
        folder.mkdir(parents=True, exist_ok=True)
        bricks = Path(f"{stem}.bricks.npy")
        write_atomically(bricks, lambda handle: np.save(handle, np.ascontiguousarray(volume.bricks)))
        write_atomically(
            Path(f"{stem}.meta.npz"),
            lambda handle: np.savez(
                handle, header=np.array(json.dumps(header)), coords=volume.coords, affine=volume.index_to_world
            ),
        )
        trim(folder, LIMIT_BYTES)
    except OSError:
        return None
    return bricks


def trim(folder: Path, limit: int) -> None:
    """Remove the entries used longest ago (by their meta file's time) until the folder's
    entries take at most ``limit`` bytes."""
    entries = []
    for meta in folder.glob("*.meta.npz"):
        stem = str(meta)[: -len(".meta.npz")]
        files = [meta, Path(f"{stem}.bricks.npy")]
        try:
            entries.append((meta.stat().st_mtime_ns, sum(f.stat().st_size for f in files if f.exists()), files))
        except OSError:
            continue
    total = sum(size for _, size, _ in entries)
    for _, size, files in sorted(entries, key=lambda entry: entry[0]):
        if total <= limit:
            break
        for file in files:
            file.unlink(missing_ok=True)
        total -= size
