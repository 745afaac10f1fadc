"""Timing a piece of work the way the benchmarks and the quality study report it."""

from __future__ import annotations

import time

import numpy as np


def timed(work, repeats: int):
    """(minimum wall seconds, median process CPU seconds, last result) of ``repeats`` runs
    after an untimed one (shader compile, upload, JIT); repeats = 0: one timed run alone
    (for slow references)."""
    if repeats:
        work()
    walls, cpus = [], []
    for _ in range(max(repeats, 1)):
        t, c = time.perf_counter(), time.process_time()
        result = work()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    return min(walls), float(np.median(cpus)), result
