"""The fuzz harness's child process: reads {"kind", "path", "options"} lines, reads each with
VolViz's readers (the source tree's ``core``, no Blender), answers one JSON line per case: its
outcome, a detail, and digests of what it read (``digest``: the values and their placement;
``values``: the values and shapes alone), which the harness compares with its seed's. Runs
with an address-space limit (``VOLVIZ_FUZZ_MEMORY`` bytes) so a read that believes a file's
huge dimensions fails here with MemoryError instead of taking the machine.

Kind ``vdb``: the bpy-free header check (``core/readers/vdb_header.py``); when the header is
accepted and bpy is importable, the file is then read fully through Blender's openvdb (VolViz's
own ``read_vdb``), bpy imported on the first such case only: the worker stays light otherwise."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import resource
import sys
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_STATE = {"limit": 3 << 30, "bpy": None}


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


def _used_bytes() -> int:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[0]) * resource.getpagesize()


def _limit_memory() -> None:
    """The address space from now on: what is mapped plus the limit."""
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    resource.setrlimit(resource.RLIMIT_AS, (_used_bytes() + _STATE["limit"], hard))


def _bpy_available() -> bool:
    """Whether bpy imports here; imported on the first call (its own mappings outside the limit)."""
    if _STATE["bpy"] is None:
        _STATE["bpy"] = importlib.util.find_spec("bpy") is not None
        if _STATE["bpy"]:
            _, hard = resource.getrlimit(resource.RLIMIT_AS)
            resource.setrlimit(resource.RLIMIT_AS, (hard, hard))
            try:
                import bpy

                bpy.utils.expose_bundled_modules()
                import openvdb  # noqa: F401
            finally:
                _limit_memory()
    return _STATE["bpy"]


class _Digest:
    """Two digests of what was read: every array (``full``), and the values alone (``values``)."""

    def __init__(self):
        self.full, self.values = hashlib.sha256(), hashlib.sha256()

    def add(self, array, placement: bool = False) -> None:
        import numpy as np

        if array is None:
            piece = b"none"
        else:
            array = np.ascontiguousarray(array)
            piece = str((array.dtype.str, array.shape)).encode() + array.tobytes()
        self.full.update(piece)
        if not placement:
            self.values.update(piece)

    def answer(self, finite: bool, detail: str) -> dict:
        return {
            "outcome": "clean" if finite else "nonfinite",
            "detail": detail,
            "digest": self.full.hexdigest(),
            "values": self.values.hexdigest(),
        }


def _volumes(volumes) -> dict:
    import numpy as np

    digest = _Digest()
    for volume in volumes:
        digest.add(volume.data)
        digest.add(volume.active)
        digest.add(np.asarray(volume.index_to_world, dtype=np.float64), placement=True)
    finite = all(np.isfinite(v.data if v.active is None else v.data[v.active]).all() for v in volumes)
    return digest.answer(finite, f"{len(volumes)} volume(s) {[v.shape for v in volumes]}")


def _read(kind: str, path: str, options: dict) -> dict:
    import numpy as np

    if kind.startswith("hook:"):
        _hook(kind.split(":", 1)[1])
        return {"outcome": "clean", "detail": "hook"}

    from volviz.core.fe_files import read_fe_mesh
    from volviz.core.particle_readers import read_particles
    from volviz.core.readers import read_grid

    if kind == "grid":
        return _volumes(read_grid(path, **options))
    if kind == "vdb":
        from volviz.core.readers.vdb_header import check_vdb_file

        header = check_vdb_file(path)
        if not _bpy_available():
            return {"outcome": "clean", "detail": f"header of {len(header.grids)} grid(s) (no bpy to read them)"}
        from volviz.addon.bridge.vdb_read import read_vdb

        return _volumes(read_vdb(path))
    digest = _Digest()
    if kind == "particles":
        p = read_particles(path, **options)
        arrays = [p.positions, p.masses, p.smoothing_lengths, getattr(p, "densities", None)]
        for array in arrays:
            digest.add(array)
        for name in sorted(p.fields):
            digest.add(p.fields[name])
        finite = all(np.isfinite(a).all() for a in arrays[:3] if a is not None)
        return digest.answer(finite, f"{len(p.masses)} particles")
    mesh = read_fe_mesh(path, **options)
    digest.add(mesh.points)
    for name in sorted(mesh.cells):
        digest.add(mesh.cells[name])
        digest.add(mesh.cell_ids[name])
    for data in (mesh.point_data, mesh.cell_data):
        for name in sorted(data):
            digest.add(data[name])
    return digest.answer(bool(np.isfinite(mesh.points).all()), f"{len(mesh.points)} points, {mesh.cell_count} cells")


def main() -> None:
    _load_volviz()
    import h5py  # noqa: F401
    import meshio  # noqa: F401
    import nibabel  # noqa: F401
    import numpy  # noqa: F401  (imports before the limit, so their mappings do not count)

    from volviz.core.errors import VolVizError

    _STATE["limit"] = int(os.environ.get("VOLVIZ_FUZZ_MEMORY", 3 << 30))
    _limit_memory()
    answers = os.fdopen(os.dup(1), "w")  # the answers' own channel: libraries print to stdout
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    print(json.dumps({"ready": True}), file=answers, flush=True)
    for line in sys.stdin:
        case = json.loads(line)
        try:
            answer = _read(case["kind"], case["path"], case.get("options") or {})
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
