"""Compute passes whose items (particles, cells) cost unevenly, dealt out to the driver's
threads in turn.

Mesa's llvmpipe runs a compute dispatch on a pool of threads (``LP_NUM_THREADS``, else one
per CPU it may use), each taking one contiguous run of the dispatch's workgroups
(``lp_cs_tpool.c``: ``iter_per_thread = workgroups / threads``), so a dispatch is as slow
as its costliest run. The SPH deposit sorts its particles by kind and place (cheap
sub-voxel ones first) and an FE mesh numbers its cells as it was meshed (a graded region
together): one run per thread left a thread with most of the work. Dealt out, run t of
the dispatch holds blocks t, t + runs, t + 2 runs, ... of the items' own order, so each
thread gets every part of the grid and every kind of item alike, and the items of a
block (DEAL_GROUPS workgroups) stay neighbours. A GPU that schedules workgroups itself
gets one run: the items in their own order. Blocks of several workgroups, not single
ones, keep two threads from adding into the same voxels at once (the timings of each way:
docs/benchmarks.md, "How the GPU pass deposits").

A shader that deals declares ``declare(info)``, includes ``dealt_lib.glsl`` and takes its
item from ``dealt_item()``; ``dispatch(shader, row_workgroups, rows)`` runs it.
"""

from __future__ import annotations

import os

DEAL_GROUPS = 4  # workgroups dealt together
LLVMPIPE_THREADS_VARIABLE = "LP_NUM_THREADS"

_runs: dict = {}


def dealt_runs() -> int:
    """How many contiguous runs of workgroups the driver gives its threads: llvmpipe's
    thread count (``LP_NUM_THREADS``, else the CPUs this process may use), 1 on any other
    GPU (cached)."""
    if "runs" not in _runs:
        import gpu

        runs = 1
        if "llvmpipe" in gpu.platform.renderer_get().lower():
            threads = os.environ.get(LLVMPIPE_THREADS_VARIABLE, "").strip()
            if threads.isdigit():
                runs = max(1, int(threads))
            elif hasattr(os, "sched_getaffinity"):
                runs = max(1, len(os.sched_getaffinity(0)))
            else:
                runs = max(1, os.cpu_count() or 1)
        _runs["runs"] = runs
    return _runs["runs"]


def declare(info) -> None:
    """The uniforms and define ``dealt_lib.glsl`` needs, in a shader's create info."""
    info.push_constant("INT", "runs")
    info.push_constant("INT", "blocks_per_run")
    info.define("DEAL_GROUPS", str(DEAL_GROUPS))


def blocks_per_run(workgroups: int, runs: int) -> int:
    """The DEAL_GROUPS blocks each of ``runs`` threads takes from ``workgroups`` (at least 1)."""
    return max(workgroups // DEAL_GROUPS // runs, 1)


def bind(shader, workgroups: int, runs: int | None = None) -> None:
    """Set a bound dealing shader's uniforms for a dispatch of ``workgroups`` workgroups
    (a multiple of DEAL_GROUPS); ``runs`` defaults to dealt_runs()."""
    runs = dealt_runs() if runs is None else runs
    shader.uniform_int("runs", runs)
    shader.uniform_int("blocks_per_run", blocks_per_run(workgroups, runs))


def dispatch(shader, row_workgroups: int, rows: int) -> None:
    """Run a bound dealing shader on (row_workgroups, rows, 1) workgroups, dealt out."""
    import gpu

    bind(shader, row_workgroups * rows)
    gpu.compute.dispatch(shader, row_workgroups, rows, 1)
