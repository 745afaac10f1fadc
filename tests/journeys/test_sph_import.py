"""SPH import in Blender and on the command line: one Volume with a grid per field, the
VDB equal to the CPU reference, fields resampled on demand, bad input leaving the scene as it was."""

import json
from pathlib import Path

import numpy as np
import pytest

from tolerances import SPH_GPU_VS_CPU_REL, SPH_MASS_REL

ROOT = Path(__file__).resolve().parents[2]


def _write_csv(path, n=2000, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.normal(size=(n, 3)) * [0.3, 0.2, 0.1] + [1.0, -2.0, 0.5]
    table = np.column_stack([pos, np.full(n, 2.0 / n), rng.uniform(10, 20, n), rng.normal(size=(n, 3))])
    np.savetxt(path, table, delimiter=",", header="x,y,z,mass,temperature,vx,vy,vz", comments="")
    return path


def _counts():
    import bpy

    return {name: len(getattr(bpy.data, name)) for name in ("objects", "volumes", "materials", "meshes")}


def test_operator_makes_one_volume_with_a_grid_per_field(addon, scene, tmp_path):
    import bpy

    path = _write_csv(tmp_path / "blob.csv")
    result = bpy.ops.volviz.import_particles(
        filepath=str(path), fields="density,temperature", resolution=40, point_cloud=True, quality="accurate"
    )
    assert result == {"FINISHED"}
    obj = bpy.data.objects["blob"]
    assert obj.type == "VOLUME" and obj.volviz.field_name == "density"
    obj.data.grids.load()
    assert sorted(g.name for g in obj.data.grids) == ["density", "temperature"]
    points = bpy.data.objects["blob particles"]
    assert len(points.data.vertices) == 2000
    record = json.loads(obj["volviz_particles"])
    assert record["fields"] == ["density", "temperature"] and max(record["grid"]["shape"]) == 40
    # The VDB holds what the CPU reference computes from the same file (independent path).
    vdb = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath), "density")[0]
    core = addon.core
    particles, _ = core.sph_estimates.complete(core.particle_readers.read_particles(path))
    grid = core.sph_grid.ResampleGrid(
        tuple(record["grid"]["origin"]), tuple(record["grid"]["spacing"]), tuple(record["grid"]["shape"])
    )
    assert record["level_h"] == 2.0 and record["box_h"] == 1.0  # the Quality preset, recorded for added fields
    settings = core.sph_deposit.DepositSettings(level_h=2.0)
    cpu, report = core.sph_deposit.resample_cpu(core.sph_deposit.plan_deposit(particles, grid, ["density"], settings))
    full = addon.addon.bridge.fields_on_demand.place_on_grid(vdb, grid).data
    assert np.abs(full - cpu["density"]).max() / cpu["density"].max() < SPH_GPU_VS_CPU_REL
    assert abs(report.mass_on_grid / 2.0 - 1) < SPH_MASS_REL


def test_a_field_added_later_is_the_only_one_resampled(addon, scene, tmp_path):
    import bpy

    path = _write_csv(tmp_path / "p.csv", n=800)
    bpy.ops.volviz.import_particles(filepath=str(path), resolution=24)
    obj = bpy.data.objects["p"]
    written = bpy.path.abspath(obj.data.filepath)
    before = addon.addon.bridge.vdb_read.read_vdb(written, "density")[0].data.copy()
    result = addon.addon.bridge.import_particles.resample_field(obj, "velocity", backend="cpu")
    assert [v.field_name for v in result.volumes] == ["velocity"]  # just that field
    names = sorted(v.field_name for v in addon.addon.bridge.vdb_read.read_vdb(written))
    assert names == ["density", "velocity"]
    after = addon.addon.bridge.vdb_read.read_vdb(written, "density")[0].data
    np.testing.assert_array_equal(after, before)
    assert obj.volviz.field_name == "velocity"
    assert json.loads(obj["volviz_particles"])["fields"] == ["density", "velocity"]


@pytest.mark.parametrize(
    "content, message",
    [("x,y,z\n", "holds no particles"), ("x,y,z,mass\n0,0,0,1\n1,1,nan,1\n", "positions of particle 1")],
)
def test_bad_particle_files_leave_the_scene_as_it_was(addon, scene, tmp_path, content, message):
    import bpy

    path = tmp_path / "bad.csv"
    path.write_text(content)
    before = _counts()
    with pytest.raises(RuntimeError) as err:
        bpy.ops.volviz.import_particles(filepath=str(path), point_cloud=True)
    assert str(path) in str(err.value) and message in str(err.value)
    assert _counts() == before
    assert not (tmp_path / "bad.vdb").exists()
    assert not list(addon.addon.ui.output_paths.output_folder().glob("bad*.vdb"))


def test_resample_sph_command_line(volviz, tmp_path):
    path = _write_csv(tmp_path / "snap.csv", n=1500)
    done = volviz(
        "resample-sph",
        path,
        "--out",
        tmp_path / "snap.vdb",
        "--resolution",
        "32",
        "--fields",
        "density,temperature,velocity_z",
        "--normalize",
        "--kernel",
        "wendland_c2",
        "--bounds",
        "0,-3,0,2,-1,1",
        "--json",
    )
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert [g["name"] for g in out["grids"]] == ["density", "temperature", "velocity_z"]
    assert out["grid"]["shape"] == [32, 32, 16] and out["grid"]["voxel_size"] == [1 / 16] * 3
    assert out["report"]["particles"] == 1500 and out["inputs"]["kernel"] == "wendland_c2"
    temperature = next(g for g in out["grids"] if g["name"] == "temperature")
    assert 10 <= temperature["max"] <= 20  # Shepard: a weighted mean of 10..20
    assert "resample-sph" in done.stderr  # the progress bar
    bad = volviz("resample-sph", tmp_path / "none.csv", "--out", tmp_path / "x.vdb", "--json", expect=2)
    assert "file not found" in json.loads(bad.stdout.strip().splitlines()[-1])["error"]
    assert out["inputs"]["box_h"] == 1.0 and out["inputs"]["level_h"] == 1.5
    cpu = volviz(
        "resample-sph",
        path,
        "--out",
        tmp_path / "cpu.vdb",
        "--resolution",
        "32",
        "--backend",
        "cpu",
        "--columns",
        "x=x,y=y,z=z,mass=mass",
        "--box-h",
        "0",
        "--level-h",
        "0",
        "--json",
    )
    assert json.loads(cpu.stdout.strip().splitlines()[-1])["inputs"]["box_h"] == 0.0
    fast = volviz(
        "resample-sph",
        path,
        "--out",
        tmp_path / "fast.vdb",
        "--resolution",
        "32",
        "--quality",
        "fastest",
        "--level-h",
        "0.6",
        "--json",
    )
    inputs = json.loads(fast.stdout.strip().splitlines()[-1])["inputs"]
    assert (inputs["quality"], inputs["level_h"], inputs["box_h"], inputs["subsamples"]) == ("fastest", 0.6, 0.0, 1)
    assert (
        json.loads(cpu.stdout.strip().splitlines()[-1])["report"]["mass_error"] > -1e-3
    )  # the bounds cut some mass off: never more on the grid


def test_the_field_menu_lists_the_files_fields_and_switches_or_resamples(addon, scene, tmp_path):
    import bpy

    path = _write_csv(tmp_path / "menu.csv", n=600)
    bpy.ops.volviz.import_particles(filepath=str(path), resolution=16)
    obj = bpy.data.objects["menu"]
    bpy.context.view_layer.objects.active = obj
    names = [item[0] for item in addon.operators.import_particles._field_items(None, bpy.context)]
    assert set(names) >= {"density", "temperature", "velocity", "velocity_x"}
    assert bpy.ops.volviz.resample_particle_field(field_name="temperature") == {"FINISHED"}
    assert obj.volviz.field_name == "temperature"
    assert 0 <= obj.volviz.value_min < obj.volviz.value_max <= 20  # the TF follows the field's range
    assert json.loads(obj["volviz_particles"])["fields"] == ["density", "temperature"]
    assert bpy.ops.volviz.resample_particle_field(field_name="density") == {"FINISHED"}  # already there: shown
    assert obj.volviz.field_name == "density"


def test_the_operator_resamples_a_snapshot_out_of_core_as_in_memory(addon, scene, tmp_path, monkeypatch):
    # File > Import with a Memory Budget: the same object and field as the in-memory import
    # (within the GPU pass's tolerance), from a VDB deposited in tiles.
    import bpy
    from snapshot_files import write_clustered_snapshot

    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=6000)
    common = {"filepath": str(path), "resolution": 48, "fields": "density"}
    assert bpy.ops.volviz.import_particles(**common, output=str(tmp_path / "memory.vdb")) == {"FINISHED"}
    budget = 4 / 1024  # GiB: tiles of 32^3 of the 48^3 grid
    tiles = []
    bridge = addon.addon.bridge.particles_out_of_core
    real_sink = bridge.TiledVDB.__call__
    monkeypatch.setattr(
        bridge.TiledVDB, "__call__", lambda self, first, grids: tiles.append(first) or real_sink(self, first, grids)
    )
    monkeypatch.setattr(addon.operators.import_particles, "particle_steps", None)  # not the in-memory path
    done = bpy.ops.volviz.import_particles(**common, output=str(tmp_path / "ooc.vdb"), memory_budget=budget)
    assert done == {"FINISHED"}
    (obj,) = [o for o in bpy.data.objects if o.type == "VOLUME" and o.data.filepath.endswith("ooc.vdb")]
    assert obj.volviz.field_name == "density" and obj.name.startswith("snap")
    assert len(tiles) > 1
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    (ours,), (theirs,) = read_vdb(tmp_path / "ooc.vdb", "density"), read_vdb(tmp_path / "memory.vdb", "density")
    assert ours.data.shape == theirs.data.shape
    assert np.abs(ours.data - theirs.data).max() <= SPH_GPU_VS_CPU_REL * theirs.data.max()


def test_a_table_out_of_core_is_refused_and_the_scene_stays_as_it_was(addon, scene, tmp_path):
    import bpy

    path = _write_csv(tmp_path / "blob.csv")
    before = _counts()
    with pytest.raises(RuntimeError, match="HDF5"):
        bpy.ops.volviz.import_particles(filepath=str(path), resolution=24, memory_budget=1.0)
    assert _counts() == before
