"""Run a benchmark peer's script and report its own peak memory.

    python peak_memory.py OUT.json SCRIPT ARGS...

Runs SCRIPT as ``__main__`` with ARGS, then writes {"peak_mb": its peak resident set} to
OUT.json. The peak is /proc/self/status' VmHWM, this process's own address space's since
its ``exec``: ``getrusage``'s ru_maxrss (and ``wait4``'s) keeps the high-water mark of the
process before the exec, so a peer started by a process holding a 4 GiB volume would be
charged for it.
"""

from __future__ import annotations

import json
import runpy
import sys
from pathlib import Path


def vm_hwm_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def main() -> None:
    out, script, *args = sys.argv[1:]
    sys.argv = [script, *args]
    sys.path.insert(0, str(Path(script).resolve().parent))
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as done:
        if done.code not in (None, 0):
            raise
    finally:
        Path(out).write_text(json.dumps({"peak_mb": vm_hwm_mb()}))


if __name__ == "__main__":
    main()
