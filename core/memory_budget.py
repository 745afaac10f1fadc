"""How much memory this process may still take, and refusing work that would not fit before
allocating it.

``available_memory_bytes`` is the kernel's own estimate of what can be allocated without
swapping (``MemAvailable`` in /proc/meminfo: free memory plus the page cache and slabs it
can reclaim), lowered to what the control group still allows where one caps the process
(``memory.max`` - ``memory.current``, cgroup v2). Free pages alone (``sysconf``) undercount
it by the page cache, which after reading a few GB of files holds gigabytes that can be had.
"""

from __future__ import annotations

import os
from pathlib import Path

from .errors import MemoryLimit

MEMINFO = Path("/proc/meminfo")
CGROUP = Path("/sys/fs/cgroup")


def _meminfo_available() -> int | None:
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _cgroup_room() -> int | None:
    try:
        limit = (CGROUP / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return max(0, int(limit) - int((CGROUP / "memory.current").read_text().strip()))
    except (OSError, ValueError):
        return None


def available_memory_bytes() -> int:
    known = [v for v in (_meminfo_available(), _cgroup_room()) if v is not None]
    if known:
        return min(known)
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError):
        return 1 << 40


def check_fits(need: int, what: str, *, path=None, element: str) -> None:
    """Refuse ``what`` (a phrase: "resampling to (2048, 2048, 2048)") needing ``need`` bytes
    when they are more than can be allocated now."""
    have = available_memory_bytes()
    if need > have:
        raise MemoryLimit(
            f"{what} needs about {need / 2**30:.1f} GiB of memory, only {have / 2**30:.1f} GiB is available",
            path=path,
            element=element,
        )


# What the resampling passes peak at, in bytes, rounded up from the peaks benchmarks/scaling.py
# measures (VmHWM above the start-up, input read included; the peaks: docs/benchmarks.md,
# "How cost grows"). SPH per voxel and field: the GPU pass's images (host memory on
# llvmpipe), the read back, the Volume and OpenVDB's copy of the grid; per particle: the
# plan (sort keys, levels, footprints).
SPH_BYTES_PER_VOXEL = 20
SPH_BYTES_PER_PARTICLE = 100  # the plan's; the particles themselves are read already
# FE scan conversion: the voxels as SPH's (owner and value images, read back, the VDB copy);
# the cells at the measured peak a cell, the .vtu read included.
FE_BYTES_PER_VOXEL = 20
FE_BYTES_PER_CELL = 800


def check_resample_fits(shape, fields: int, bytes_per_voxel: int, extra: int = 0, *, what: str, path=None) -> None:
    """Refuse a resampling onto a grid of ``shape`` with ``fields`` fields whose peak
    (``bytes_per_voxel`` a voxel and field, plus ``extra`` bytes) cannot be allocated now."""
    voxels = 1
    for n in shape:
        voxels *= int(n)
    fields = max(1, int(fields))
    need = voxels * bytes_per_voxel * fields + int(extra)
    check_fits(need, f"{what} onto {tuple(int(n) for n in shape)} ({fields} field(s))", path=path, element="grid")
