"""Baking a series at scale: one Dask task per time step.

``volviz bake SERIES --out DIR --workers N`` starts a local cluster of N worker
processes; ``--scheduler ADDRESS`` uses an existing Dask distributed scheduler
(its workers need this environment: bpy and VolViz, as ``./volviz`` has). Each
task converts one step and writes its VDB to a temporary name that it renames
when complete (``vdb_write.write_vdb``), so a task that dies leaves nothing a
reader could take for a finished step, and Dask simply runs it again on
another worker. Only the parent process writes ``bake.json``, from the tasks'
results, so the manifest never races.

Workers import the installed extension under its own package name (e.g.
``bl_ext.user_default.volviz``): ``VolVizWorkerSetup`` recreates the parent
namespace packages Blender would, pointing at the extension's folders.
"""

from __future__ import annotations

from pathlib import Path

from ...core.errors import VolVizError
from .extension import PACKAGE, PACKAGE_DIR


def _distributed():
    try:
        import distributed
    except ImportError:
        raise VolVizError(
            "baking on Dask needs dask and distributed (pip install 'dask[distributed]'); "
            "without --workers or --scheduler the bake runs here, step by step",
            element="--workers",
        ) from None
    return distributed


# Functions and classes whose module a worker cannot import are sent by value (cloudpickle);
# the worker set-up must be, since it is what makes the extension importable there.
BOOTSTRAP = "volviz_worker_bootstrap"


def _setup(self, worker):
    """On a worker: make ``self.package`` importable (Blender's namespace packages, pointing at
    the extension's parent folders), with bpy first (openvdb comes with it)."""
    import importlib
    import os
    import sys
    import types

    # A spawned worker inherits the parent's sys.path, which (bpy imported there) starts with
    # Blender's script folders: their `bpy` package would shadow the bpy module itself.
    sys.path[:] = [p for p in sys.path if f"{os.sep}scripts{os.sep}" not in p + os.sep or "bpy" not in p]
    import bpy  # noqa: F401

    parts = self.package.split(".")
    folder = Path(self.package_dir)
    for depth in range(len(parts) - 1, 0, -1):
        folder = folder.parent
        name = ".".join(parts[:depth])
        if name not in sys.modules:
            module = types.ModuleType(name)
            module.__path__ = [str(folder)]
            sys.modules[name] = module
    importlib.import_module(self.package + ".addon.bridge.step_conversion")


def _init(self, package, package_dir):
    self.package, self.package_dir = package, package_dir


def worker_setup_plugin():
    """A WorkerPlugin that imports VolViz on every worker as it starts (and restarts)."""
    distributed = _distributed()
    for function in (_setup, _init):
        function.__module__ = BOOTSTRAP
    namespace = {"__init__": _init, "setup": _setup, "name": "volviz-setup", "__module__": BOOTSTRAP}
    plugin = type("VolVizWorkerSetup", (distributed.WorkerPlugin,), namespace)
    return plugin(PACKAGE, PACKAGE_DIR)


def open_client(scheduler: str | None = None, workers: int | None = None):
    """(client, cluster or None): a client of ``scheduler``, or of a new local cluster of
    ``workers`` single-threaded processes. The caller closes both."""
    distributed = _distributed()
    cluster = None
    if scheduler:
        try:
            client = distributed.Client(scheduler, timeout=30)
        except OSError as err:
            raise VolVizError(f"cannot reach the Dask scheduler: {err}", element=scheduler) from None
    else:
        if workers is not None and workers < 1:
            raise VolVizError(f"--workers must be >= 1, got {workers}", element="--workers")
        cluster = distributed.LocalCluster(
            n_workers=workers or 2, threads_per_worker=1, processes=True, dashboard_address=None
        )
        client = distributed.Client(cluster)
    client.register_plugin(worker_setup_plugin())
    return client, cluster


def bake_task(path: str, kind: str, options, stem: str, part, target: str) -> dict:
    """One step, on a worker: convert, write atomically, return what the manifest records."""
    from ...gpu_shaders.gpu_context import init_gpu
    from .step_conversion import convert_and_write

    if kind != "grid" and options.backend == "gpu":
        init_gpu()
    return {"corners": convert_and_write(path, kind, options, stem, part, target)}


def run_tasks(client, tasks):
    """Submit ``tasks`` ((key, args) for ``bake_task``); yield (key, result) as each finishes.
    A task lost with its worker is rescheduled by Dask; one that raises is retried twice."""
    distributed = _distributed()
    futures = {
        client.submit(bake_task, *args, key=f"volviz-bake-{key}", pure=False, retries=2): key for key, args in tasks
    }
    for future in distributed.as_completed(futures):
        yield futures[future], future.result()
