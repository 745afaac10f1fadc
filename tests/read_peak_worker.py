"""A child process measuring what one read peaks at: ``python read_peak_worker.py WARM BIG``
reads WARM (a small file of the same kind: the reader's libraries and codecs loaded), resets
the peak resident size (``/proc/self/clear_refs``), reads BIG with tracemalloc on and prints
{"rss": bytes, "traced": bytes}: the growth of the resident peak over the resident size
before the read (what C++ libraries such as VTK allocate counts too), and tracemalloc's peak
(numpy's buffers)."""

from __future__ import annotations

import json
import sys
import tracemalloc

from fuzz_worker import _load_volviz


def _status(field: str) -> int:
    with open("/proc/self/status") as handle:
        return next(int(line.split()[1]) * 1024 for line in handle if line.startswith(field + ":"))


def main(warm: str, big: str) -> None:
    _load_volviz()
    from volviz.core.readers import read_grid

    read_grid(warm)
    with open("/proc/self/clear_refs", "w") as handle:
        handle.write("5")  # the peak resident size starts again from the resident size now
    before = _status("VmRSS")
    tracemalloc.start()
    volumes = read_grid(big)
    traced = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(json.dumps({"rss": _status("VmHWM") - before, "traced": traced, "volumes": len(volumes)}))


if __name__ == "__main__":
    main(*sys.argv[1:3])
