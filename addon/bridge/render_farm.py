"""Rendering a scene's frames on a Dask cluster: one task per frame.

``volviz render SCENE --frames A-B --scheduler ADDRESS`` (or ``--workers N``: a local
cluster) sends each frame to a worker (the bakes' cluster, ``dask_bake.open_client``; its
workers need this environment: bpy and VolViz). Blender renders only on its main thread,
and a Dask worker runs tasks on threads of its own: each worker keeps one render process
(``RenderProcess``: bpy on its own main thread, VolViz registered as Blender would on
enabling it, the scene opened once), which dies with the worker. It sets the frame and
renders it as a serial render does (``render_check.render_engine``, the frame as the
seed: the same image), laying the legend over it where asked, and writes it to a temporary
name it renames when complete: a worker that dies leaves no frame a rerun could take for
finished, and Dask runs its frames again on another worker. Frames already on disk are
skipped when the scene's Overwrite is off (Blender's Output > Overwrite).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

from ...core.errors import VolVizError
from .dask_bake import _distributed
from .extension import PACKAGE, PACKAGE_DIR

_opened: dict = {}  # on a worker: the scene file it has open (path -> modification time)


def _ensure_scene(blend: str):
    """On a worker: VolViz registered and ``blend`` open (opened again when it changed)."""
    import importlib

    import bpy

    package = importlib.import_module(PACKAGE)
    if not hasattr(bpy.types.Object, "volviz"):
        package.register()
    stamp = os.stat(blend).st_mtime_ns
    if _opened.get(blend) != stamp:
        bpy.ops.wm.open_mainfile(filepath=blend)
        _opened.clear()
        _opened[blend] = stamp
    return bpy.context.scene


# The render process's program: VolViz's package made importable under its installed name (the
# namespace packages Blender makes), then ``serve`` on the process's main thread.
SERVER_CODE = """
import importlib, os, sys, types
from pathlib import Path
answers = os.dup(1)  # the answers' own channel; everything printed goes to stderr, Blender's C code too
os.dup2(2, 1)
sys.stdout = sys.stderr
package, folder = sys.argv[1], Path(sys.argv[2])
import bpy
parts = package.split(".")
for depth in range(len(parts) - 1, 0, -1):
    folder = folder.parent
    name = ".".join(parts[:depth])
    if name not in sys.modules:
        module = types.ModuleType(name)
        module.__path__ = [str(folder)]
        sys.modules[name] = module
importlib.import_module(package + ".addon.bridge.render_farm").serve(answers)
"""


class RenderProcess:
    """A process rendering frames for one Dask worker (one at a time): JSON lines of
    ``render_frame``'s arguments in, of its results out."""

    def __init__(self):
        self._process = subprocess.Popen(
            [sys.executable, "-c", SERVER_CODE, PACKAGE, PACKAGE_DIR],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        self._lock = threading.Lock()

    def render(self, request: dict) -> dict:
        with self._lock:
            self._process.stdin.write(json.dumps(request) + "\n")
            self._process.stdin.flush()
            line = self._process.stdout.readline()
        if not line:
            raise RuntimeError(f"the render process died (status {self._process.poll()})")
        answer = json.loads(line)
        if "error" in answer:
            raise VolVizError(answer["error"], element=f"frame {request['frame']}")
        return answer


_process: list = []  # on a worker: its render process


def render_task(blend: str, frame: int, engine: str, spp: int, target: str, options: dict) -> dict:
    """One frame, on a worker, by its render process (started on the first frame)."""
    if not _process or _process[0]._process.poll() is not None:
        _process[:] = [RenderProcess()]
    request = {"blend": blend, "frame": frame, "engine": engine, "spp": spp, "target": target, "options": options}
    return {**_process[0].render(request), "pid": os.getpid()}


def serve(answer_fd: int) -> None:
    """The render process's loop: each stdin line's frame rendered (``render_frame``), its
    result or its error as one line on ``answer_fd`` (its stdout, kept apart before bpy
    was imported: everything printed goes to stderr)."""
    answers = os.fdopen(answer_fd, "w")
    for line in sys.stdin:
        request = json.loads(line)
        try:
            answer = render_frame(**request)
        except VolVizError as err:
            answer = {"error": str(err)}
        answers.write(json.dumps(answer) + "\n")
        answers.flush()


def render_frame(blend: str, frame: int, engine: str, spp: int, target: str, options: dict) -> dict:
    """One frame, in a render process: rendered, its legend laid over it where asked, written
    to ``target`` atomically; (frame, path, seconds)."""
    from ...gpu_shaders.gpu_context import init_gpu
    from .image_files import save_image
    from .render_check import frame_with_legends, render_engine

    if engine == "preview":
        init_gpu()
    scene = _ensure_scene(blend)
    scene.render.resolution_x, scene.render.resolution_y = options["resolution"]
    scene.render.resolution_percentage = options["percentage"]
    scene.frame_set(frame)
    start = time.perf_counter()
    image = render_engine(scene, engine, spp, seed=frame, denoise=options["denoise"])
    image = frame_with_legends(scene, image, options["legend"], options["scale"])
    target = Path(target)
    partial = target.with_name(f".{target.stem}.{os.getpid()}.partial{target.suffix}")
    try:
        save_image(partial, image)
        os.replace(partial, target)
    finally:
        partial.unlink(missing_ok=True)
    return {"frame": frame, "path": str(target), "seconds": time.perf_counter() - start}


def farm_frames(client, blend, engine: str, spp: int, frames: list, targets: dict, options: dict, on_done=None):
    """Step generator over the frames rendered on ``client``'s workers, (done, total) as each
    lands; returns ({frame: path}, {frame: seconds}). ``targets``: frame -> path; frames whose
    target exists when ``options['skip_existing']`` are not sent. A frame lost with its worker
    is rescheduled by Dask; one that raises is retried twice, then its error is raised."""
    distributed = _distributed()
    todo = [f for f in frames if not (options.get("skip_existing") and Path(targets[f]).is_file())]
    paths = {f: str(targets[f]) for f in frames if f not in todo}
    seconds = {}
    futures = {
        client.submit(
            render_task,
            str(Path(blend).resolve()),
            frame,
            engine,
            spp,
            str(Path(targets[frame]).resolve()),
            options,
            key=f"volviz-frame-{frame}-{os.getpid()}",
            pure=False,
            retries=2,
        ): frame
        for frame in todo
    }
    yield len(paths), len(frames)
    for future in distributed.as_completed(futures):
        result = future.result()
        paths[result["frame"]] = result["path"]
        seconds[result["frame"]] = result["seconds"]
        if on_done is not None:
            on_done(result)
        yield len(paths), len(frames)
    return dict(sorted(paths.items())), seconds
