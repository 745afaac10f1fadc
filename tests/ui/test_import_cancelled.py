"""An import cancelled halfway (Esc in the UI: the operator stops taking its steps and closes
them) makes nothing in Blender and writes no file, in the output folder or beside the source;
the same import run to its end does both (so the check can see them).

Background Blender records no operator undo steps (``window_manager.print_undo_steps``
lists only explicit pushes there), so the undo stack itself is not observable here: an
operator that returns CANCELLED pushes none in a UI session either, and these imports
return CANCELLED on Esc and on every error (tests/bridge/test_import_and_vdb.py)."""

from pathlib import Path

import numpy as np
import pytest
from test_fe_import import _write as write_vtu
from test_sph_import import _write_csv


def _state(addon, *folders):
    import bpy

    counts = {name: len(getattr(bpy.data, name)) for name in ("objects", "volumes", "materials", "meshes", "images")}
    files = sorted(str(p) for folder in folders for p in Path(folder).rglob("*"))
    return counts, files


KINDS = ("grid", "particles", "mesh")


def _source(kind: str, folder: Path) -> Path:
    folder.mkdir()
    if kind == "grid":
        np.save(folder / "g.npy", np.random.default_rng(0).random((12, 10, 8)))
        return folder / "g.npy"
    if kind == "particles":
        return _write_csv(folder / "snap.csv", n=400)
    return write_vtu(folder / "mesh.vtu")


def _steps(addon, kind: str, path: Path, vdb_path=None):
    if kind == "grid":
        return addon.addon.bridge.import_grid.grid_import_steps(path, vdb_path)
    passes = addon.addon.bridge.resample_passes
    if kind == "particles":
        source = addon.core.particle_pipeline.ParticleSource(str(path))
        return addon.core.particle_pipeline.particle_steps(source, passes.sph_pass("gpu"), resolution=16)
    return addon.core.mesh_pipeline.mesh_steps(str(path), passes.fe_pass("gpu"), resolution=16)


def _run_operator(kind: str, path: Path):
    import bpy

    operator = {
        "grid": bpy.ops.volviz.import_npy,
        "particles": bpy.ops.volviz.import_particles,
        "mesh": bpy.ops.volviz.import_fe_mesh,
    }[kind]
    options = {} if kind == "grid" else {"resolution": 16}
    return operator(filepath=str(path), **options)


@pytest.mark.parametrize("kind", KINDS)
def test_an_import_cancelled_halfway_makes_and_writes_nothing(addon, scene, tmp_path, kind):
    path = _source(kind, tmp_path / "source")
    # How many steps the import takes (a grid's run writes its VDB: elsewhere).
    count = sum(1 for _ in _steps(addon, kind, path, tmp_path / "counting" / "g.vdb"))
    output = addon.addon.ui.output_paths.output_folder()
    before = _state(addon, path.parent, output)
    steps = _steps(addon, kind, path)
    for _ in range(count):  # every step (the work after the last one returns the result) ...
        next(steps)
    steps.close()  # ... then cancelled, as the operator's Esc does
    assert count >= 3
    assert _state(addon, path.parent, output) == before
    assert _run_operator(kind, path) == {"FINISHED"}
    counts, files = _state(addon, path.parent, output)
    assert counts["objects"] > before[0]["objects"] and len(files) > len(before[1])


def test_an_out_of_core_import_cancelled_halfway_leaves_no_file(addon, scene, tmp_path):
    # Esc at the last step of --memory-budget's import (tiles deposited, the VDB not yet
    # written): no VDB, no scratch file left, nothing made.
    from snapshot_files import write_clustered_snapshot

    (tmp_path / "source").mkdir()
    path = write_clustered_snapshot(tmp_path / "source" / "snap.hdf5", n=4000)
    ooc = addon.addon.bridge.particles_out_of_core
    source = addon.core.particle_pipeline.ParticleSource(str(path))
    scratch = addon.core.playback_cache.volviz_cache_folder("out_of_core")
    scratch.mkdir(parents=True, exist_ok=True)
    budget = 4 * 2**20  # several tiles: the particles go through scratch files
    count = sum(1 for _ in ooc.out_of_core_import_steps(source, budget, tmp_path / "counting.vdb", resolution=40))
    output = addon.addon.ui.output_paths.output_folder()
    before = _state(addon, path.parent, output, scratch)
    steps = ooc.out_of_core_import_steps(source, budget, output / "snap.vdb", resolution=40)
    stages = {next(steps)[0] for _ in range(count)}
    assert {"scan", "bin", "deposit"} <= stages
    steps.close()
    assert _state(addon, path.parent, output, scratch) == before
