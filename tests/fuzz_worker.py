"""The fuzz harness's child process: reads {"kind", "path"} lines, reads each with VolViz's
readers (the source tree's ``core``, no Blender), answers one JSON line per case. Runs
with an address-space limit (``VOLVIZ_FUZZ_MEMORY`` bytes) so a read that believes a
file's huge dimensions fails here with MemoryError instead of taking the machine."""

from __future__ import annotations

import importlib.util
import json
import os
import resource
import sys
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _load_volviz():
    spec = importlib.util.spec_from_file_location(
        "volviz", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules["volviz"] = module
    spec.loader.exec_module(module)


def _hook(name: str):
    """Cases that misbehave on purpose, so the harness's own detection is tested."""
    import time

    if name == "raise":
        raise KeyError("a hook's traceback")
    if name == "exit":
        os._exit(139)
    if name == "sleep":
        time.sleep(60)
    if name == "allocate":
        return bytearray(64 << 30)
    return None


def _read(kind: str, path: str):
    import numpy as np

    if kind.startswith("hook:"):
        _hook(kind.split(":", 1)[1])
        return True, "hook"

    from volviz.core.fe_files import read_fe_mesh
    from volviz.core.particle_readers import read_particles
    from volviz.core.readers import read_grid

    if kind == "grid":
        volumes = read_grid(path)
        finite = all(np.isfinite(v.data if v.active is None else v.data[v.active]).all() for v in volumes)
        return finite, f"{len(volumes)} volume(s) {[v.shape for v in volumes]}"
    if kind == "particles":
        p = read_particles(path)
        arrays = [a for a in (p.positions, p.smoothing_lengths, p.masses) if a is not None]
        return all(np.isfinite(a).all() for a in arrays), f"{len(p.masses)} particles"
    mesh = read_fe_mesh(path)
    return bool(np.isfinite(mesh.points).all()), f"{len(mesh.points)} points"


def main() -> None:
    _load_volviz()
    import h5py  # noqa: F401
    import meshio  # noqa: F401
    import nibabel  # noqa: F401
    import numpy  # noqa: F401  (imports before the limit, so their mappings do not count)

    from volviz.core.errors import VolVizError

    limit = int(os.environ.get("VOLVIZ_FUZZ_MEMORY", 3 << 30))
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    used = 0
    with open("/proc/self/statm") as statm:
        used = int(statm.read().split()[0]) * resource.getpagesize()
    resource.setrlimit(resource.RLIMIT_AS, (used + limit, hard))
    answers = os.fdopen(os.dup(1), "w")  # the answers' own channel: libraries print to stdout
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    print(json.dumps({"ready": True}), file=answers, flush=True)
    for line in sys.stdin:
        case = json.loads(line)
        try:
            finite, detail = _read(case["kind"], case["path"])
            answer = {"outcome": "clean" if finite else "nonfinite", "detail": detail}
        except VolVizError as err:
            answer = {"outcome": "refused", "detail": str(err)}
        except MemoryError:
            answer = {"outcome": "memory", "detail": "MemoryError"}
        except BaseException as err:  # noqa: BLE001  (what the harness exists to find)
            tb = traceback.extract_tb(err.__traceback__)[-1]
            answer = {
                "outcome": "traceback",
                "detail": f"{type(err).__name__}: {err} ({Path(tb.filename).name}:{tb.lineno})"[:500],
            }
        print(json.dumps(answer), file=answers, flush=True)


if __name__ == "__main__":
    main()
