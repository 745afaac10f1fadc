"""Playing volume movies: the next time steps are decoded ahead in a background thread.

A ``frame_change_post`` handler asks, for every previewed VolViz sequence, for the files
of the next ``AHEAD`` frames in the direction playback is going (forwards, or backwards
when scrubbing back); one worker thread reads them (OpenVDB) and fits them to the GPU's
limits. When the draw needs a step, ``take`` hands over the decoded volume; if it is not
ready the draw waits for it or decodes it itself, and that is a stall. ``STATS`` counts
frames, stalls and the time spent waiting, decoding and uploading; the panel shows them.
Uploading stays on the drawing thread (GPU textures belong to its context).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import bpy

AHEAD = 3  # steps decoded ahead of the frame shown
# Without a window nothing draws the preview (command-line renders): decoding ahead would be
# work for nothing. Benchmarks and tests that draw offscreen switch it on.
PREFETCH_WITHOUT_WINDOW = False
KEEP = 2 * AHEAD + 2  # decoded steps kept (behind and ahead), least recently used dropped


@dataclass
class PlaybackStats:
    frames: int = 0  # steps taken by the draw
    stalls: int = 0  # of those, steps that were not decoded in time
    wait_s: float = 0.0  # time the draw spent waiting for or decoding them
    decode_s: float = 0.0  # last decode (background), seconds
    upload_s: float = 0.0  # last upload (drawing thread), seconds

    def describe(self) -> str:
        return (
            f"{self.frames} steps shown, {self.stalls} stalls ({self.wait_s * 1000:.0f} ms waited); "
            f"decode {self.decode_s * 1000:.0f} ms, upload {self.upload_s * 1000:.0f} ms"
        )


STATS = PlaybackStats()


class Prefetcher:
    """Decoded steps by (file, field): futures of (volume, level)."""

    def __init__(self):
        self._pool = None
        self._lock = threading.Lock()
        self._futures: OrderedDict = OrderedDict()
        self._limit = None

    def _decode(self, key):
        from ...gpu_shaders.volume_fit import PREVIEW_MEMORY_BUDGET
        from ...operators.vdb_files import read_vdb
        from ..multiresolution import fit

        t = time.perf_counter()
        path, field = key
        volume = read_vdb(path, field or None)[0]
        shown = fit(volume, self._limit, PREVIEW_MEMORY_BUDGET)
        STATS.decode_s = time.perf_counter() - t
        return shown

    def _texture_limit(self) -> int:
        if self._limit is None:
            import gpu

            from ...gpu_shaders.volume_fit import MAX_3D_TEXTURE_SIZE

            self._limit = min(gpu.capabilities.max_texture_size_get(), MAX_3D_TEXTURE_SIZE)
        return self._limit

    def request(self, keys) -> None:
        """Start decoding every (path, field) not decoded or under way."""
        try:
            self._texture_limit()  # read on this (the main) thread: the worker must not touch gpu
        except SystemError:
            return  # no GPU context here: nothing draws the preview
        with self._lock:
            if self._pool is None:
                self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="volviz-prefetch")
            for key in keys:
                if key in self._futures:
                    self._futures.move_to_end(key)
                    continue
                self._futures[key] = self._pool.submit(self._decode, key)
            while len(self._futures) > KEEP:
                _, old = self._futures.popitem(last=False)
                old.cancel()

    def ready(self, key) -> bool:
        with self._lock:
            future = self._futures.get(key)
        return future is not None and future.done()

    def take(self, key):
        """(volume, level) for the draw: decoded ahead (no stall), or waited for / decoded now (a stall)."""
        STATS.frames += 1
        with self._lock:
            future: Future | None = self._futures.get(key)
        if future is not None and future.done() and not future.cancelled():
            return future.result()
        STATS.stalls += 1
        t = time.perf_counter()
        try:
            if future is not None and not future.cancelled():
                return future.result()
            self._texture_limit()
            return self._decode(key)
        finally:
            STATS.wait_s += time.perf_counter() - t

    def wait_all(self) -> None:
        """Block until every requested step is decoded (tests, benchmarks)."""
        with self._lock:
            futures = list(self._futures.values())
        for future in futures:
            if not future.cancelled():
                future.exception()

    def clear(self) -> None:
        with self._lock:
            for future in self._futures.values():
                future.cancel()
            self._futures.clear()


PREFETCHER = Prefetcher()
_last_frame = {"frame": None}


def upcoming_keys(obj, frame: int, direction: int) -> list:
    """(file, field) of the next AHEAD frames an object's sequence shows, in playback order."""
    from ...operators.volume_object import volume_file_at

    keys = []
    for k in range(1, AHEAD + 1):
        path = volume_file_at(obj, frame + direction * k)
        if path is not None and Path(path).is_file():
            keys.append((str(path), obj.volviz.field_name))
    return keys


@bpy.app.handlers.persistent
def on_frame_change(scene, depsgraph=None) -> None:
    if bpy.app.background and not PREFETCH_WITHOUT_WINDOW:
        return
    frame = scene.frame_current
    previous = _last_frame["frame"]
    direction = -1 if previous is not None and frame < previous else 1
    _last_frame["frame"] = frame
    for obj in scene.objects:
        if obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.show_preview and obj.data.is_sequence:
            PREFETCHER.request(upcoming_keys(obj, frame, direction))


def register_handler() -> None:
    if on_frame_change not in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.append(on_frame_change)


def unregister_handler() -> None:
    if on_frame_change in bpy.app.handlers.frame_change_post:
        bpy.app.handlers.frame_change_post.remove(on_frame_change)
    PREFETCHER.clear()
