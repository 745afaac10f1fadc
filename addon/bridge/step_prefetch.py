"""Playing volume movies: the next time steps are decoded ahead in a background thread.

A ``frame_change_post`` handler asks, for every previewed VolViz sequence, for the files
of the next ``AHEAD`` frames in the direction playback is going (forwards, or backwards
when scrubbing back); one worker thread reads them (OpenVDB), fits them to the GPU's
limits and takes their empty-space brick ranges, or reads all that back from the playback
cache on disk (``playback_cache``: one raw read, no VDB decode), writing it there on the first
decode. When the draw needs a step, ``take``
hands over the decoded step; if it is not ready the draw waits for it or decodes it
itself, and that is a stall. Uploading stays on the main thread (GPU textures belong to
its context): ``preview_cache`` uploads the next decoded step ahead, between frames.
``STATS`` counts frames, stalls, steps uploaded ahead and the time spent waiting,
decoding and uploading; the panel shows them.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

AHEAD = 3  # steps decoded ahead of the frame shown
# Without a window nothing draws the preview (command-line renders): decoding ahead would be
# work for nothing. Benchmarks and tests that draw offscreen switch it on.
PREFETCH_WITHOUT_WINDOW = False
# Decoded steps stay in memory (behind and ahead, least recently used dropped) up to this
# many bytes, so scrubbing back, or a movie short enough to fit looping round, decodes
# nothing again; at least MIN_KEEP steps are kept whatever their size.
MEMORY_BUDGET = 2 << 30
MIN_KEEP = 2 * AHEAD + 2
# The playback cache on disk (Preferences: Playback Cache): each step decoded once from its
# VDB, then read back raw; its voxels' precision on disk (``playback_cache.PRECISIONS``).
USE_PLAYBACK_CACHE = True
PLAYBACK_CACHE_PRECISION = "float32"


@dataclass
class PlaybackStats:
    frames: int = 0  # steps the draw swapped in
    stalls: int = 0  # of those, steps that were not decoded in time
    uploaded_ahead: int = 0  # of those, steps already on the GPU (uploaded between frames)
    wait_s: float = 0.0  # time the draw spent waiting for or decoding them
    decode_s: float = 0.0  # last decode (background), seconds
    upload_s: float = 0.0  # last upload (main thread), seconds
    cache_hits: int = 0  # steps read back from the playback cache
    cache_writes: int = 0  # steps decoded from their VDB and written to it
    cache_error: str = ""  # why the last write failed ("" when none did)

    def describe(self) -> str:
        text = (
            f"{self.frames} steps shown, {self.stalls} stalls ({self.wait_s * 1000:.0f} ms waited), "
            f"{self.uploaded_ahead} uploaded ahead; decode {self.decode_s * 1000:.0f} ms, "
            f"upload {self.upload_s * 1000:.0f} ms; cache {self.cache_hits} read, {self.cache_writes} written"
        )
        return f"{text} ({self.cache_error})" if self.cache_error else text


STATS = PlaybackStats()


@dataclass(frozen=True)
class DecodedStep:
    """A time step ready to upload: the volume fitted to the GPU, its level, and the
    brick value ranges its first frame's empty-space skipping needs."""

    volume: object
    level: int
    brick_ranges: tuple


class Prefetcher:
    """Decoded steps by (file, field): futures of DecodedStep."""

    def __init__(self):
        self._pool = None
        self._lock = threading.Lock()
        self._futures: OrderedDict = OrderedDict()
        self._limit = None

    def _decode(self, key):
        from ...core import playback_cache
        from ...core.empty_space import brick_value_ranges
        from ...gpu_shaders.volume_fit import fit_to_gpu
        from .vdb_read import read_vdb

        t = time.perf_counter()
        path, field = key
        cached = playback_cache.read(path, field or None, self._limit) if USE_PLAYBACK_CACHE else None
        if cached is not None:
            STATS.cache_hits += 1
            step = DecodedStep(cached.volume, cached.level, cached.brick_ranges)
        else:
            volume, level = fit_to_gpu(read_vdb(path, field or None)[0], limit=self._limit)
            step = DecodedStep(volume, level, brick_value_ranges(volume.data))
            if USE_PLAYBACK_CACHE:
                try:
                    entry = playback_cache.CachedStep(step.volume, step.level, step.brick_ranges)
                    playback_cache.write(path, field or None, self._limit, entry, PLAYBACK_CACHE_PRECISION)
                    STATS.cache_writes += 1
                except OSError as err:  # a full or read-only disk: play on from the VDBs
                    STATS.cache_error = f"playback cache not written: {err}"
        STATS.decode_s = time.perf_counter() - t
        return step

    def _texture_limit(self) -> int:
        if self._limit is None:
            from ...gpu_shaders.volume_fit import texture_limit

            self._limit = texture_limit()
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
            keep = self._keep()
            while len(self._futures) > keep:
                _, old = self._futures.popitem(last=False)
                old.cancel()

    def _keep(self) -> int:
        """Steps kept: as many as MEMORY_BUDGET holds, judged by the decoded ones' size."""
        sizes = [
            f.result().volume.data.nbytes
            for f in self._futures.values()
            if f.done() and not f.cancelled() and not f.exception()
        ]
        if not sizes:
            return MIN_KEEP
        return max(MIN_KEEP, int(MEMORY_BUDGET // max(sizes)))

    def ready(self, key) -> bool:
        with self._lock:
            future = self._futures.get(key)
        return future is not None and future.done()

    def take(self, key) -> DecodedStep:
        """The step for the draw: decoded ahead (no stall), or waited for / decoded now (a stall)."""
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
            done = Future()
            done.set_result(self._decode(key))
            with self._lock:
                self._futures[key] = done  # kept like those decoded ahead
            return done.result()
        finally:
            STATS.wait_s += time.perf_counter() - t

    def peek(self, key) -> DecodedStep | None:
        """The decoded step if it is ready (never waits)."""
        with self._lock:
            future = self._futures.get(key)
        if future is None or not future.done() or future.cancelled() or future.exception() is not None:
            return None
        return future.result()

    def wait_all(self) -> None:
        """Block until every requested step is decoded (tests, benchmarks)."""
        with self._lock:
            futures = list(self._futures.values())
        for future in futures:
            if not future.cancelled():
                future.exception()

    def clear(self) -> None:
        """Forget every step, and the direction of play (a fresh start plays forwards: the
        last file's scrubbing back must not send the first frames' decoding the wrong way)."""
        with self._lock:
            for future in self._futures.values():
                future.cancel()
            self._futures.clear()
        _last_frame.update(frame=None, direction=1)


PREFETCHER = Prefetcher()
_last_frame = {"frame": None, "direction": 1}


def playback_direction() -> int:
    """+1 while frames go forwards, -1 while they go back (from the last frame change)."""
    return _last_frame["direction"]


def frame_after(frame: int, steps: int, frame_range: tuple[int, int]) -> int:
    """The frame ``steps`` frames on from ``frame`` (negative: back) as playback goes:
    it loops over the scene's range (start, end), as Blender's playback does."""
    start, end = frame_range
    if not start <= frame <= end:
        return frame + steps  # outside the range: no loop
    return start + (frame - start + steps) % (end - start + 1)


def direction_of(previous: int | None, frame: int, frame_range: tuple[int, int]) -> int:
    """+1 forwards, -1 backwards, from the last frame to this one; the loop from the
    range's end to its start goes on forwards (and from its start to its end, back)."""
    start, end = frame_range
    if previous is None or frame == previous:
        return _last_frame["direction"]
    if (previous, frame) == (end, start) and start < end:
        return 1
    if (previous, frame) == (start, end) and start < end:
        return -1
    return 1 if frame > previous else -1


def upcoming_keys(obj, frame: int, direction: int, frame_range: tuple[int, int]) -> list:
    """(file, field) of the next AHEAD steps an object's sequence shows after ``frame``, in
    playback order, looping over the scene's frame range: the files of the frames to come
    (a slow-motion frame that blends two steps shows both), not those shown now."""
    from .sequence_frames import sequence_stride, steps_shown_at

    field = obj.volviz.field_name
    shown_now = {str(p) for p in steps_shown_at(obj, frame)[0]}
    keys = []
    for k in range(1, AHEAD * sequence_stride(obj) + 1):
        for path in steps_shown_at(obj, frame_after(frame, direction * k, frame_range))[0]:
            key = (str(path), field)
            if key[0] not in shown_now and key not in keys and path.is_file():
                keys.append(key)
        if len(keys) >= AHEAD:
            return keys[:AHEAD]
    return keys


def note_frame(scene) -> int:
    """Record the frame shown and the direction of play (forward, or back when the
    frame went down not by wrapping round the range); the direction."""
    frame = scene.frame_current
    direction = direction_of(_last_frame["frame"], frame, (scene.frame_start, scene.frame_end))
    _last_frame.update(frame=frame, direction=direction)
    return direction
