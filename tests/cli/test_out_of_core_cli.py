"""``volviz resample-sph --memory-budget``: the out-of-core path through the command line,
against the in-memory path on the same snapshot (both on the GPU pass).

Oracle: the in-memory import's VDB. The tiles are deposited by the same plan, on the GPU
with its own per-tile scales and its float32 atomics' order: within SPH_GPU_VS_CPU_REL of
the field's largest value, the tolerance of the GPU pass against the CPU reference."""

from __future__ import annotations

import json

import numpy as np
from snapshot_files import write_clustered_snapshot

from tolerances import SPH_GPU_VS_CPU_REL


def _run(addon, capsys, args):
    assert addon.cli.command_line.main([*args, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


def _grids(addon, path):
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    return {g.name: g for g in vdb.readAll(str(path))[0]}


def _dense(grid, shape, vector=False):
    out = np.zeros((*[n + 2 for n in shape], 3) if vector else [n + 2 for n in shape], np.float32)
    grid.copyToArray(out, ijk=(-1, -1, -1))  # the data and its ring
    return out


def test_out_of_core_vdb_equals_the_in_memory_one(addon, tmp_path, capsys):
    snap = write_clustered_snapshot(tmp_path / "snap.hdf5", n=12000)
    common = ["resample-sph", str(snap), "--resolution", "64", "--fields", "density,Temperatures", "--vectors",
              "velocity", "--bounds", "-2,-2,-2,2,2,2.5"]  # fmt: skip
    memory = _run(addon, capsys, [*common, "--out", str(tmp_path / "memory.vdb")])
    ooc = _run(addon, capsys, [*common, "--out", str(tmp_path / "ooc.vdb"), "--memory-budget", "64M",
                               "--blend", str(tmp_path / "ooc.blend")])  # fmt: skip
    assert ooc["out_of_core"]["tile"] < 64, ooc["out_of_core"]
    assert ooc["grid"] == memory["grid"]
    assert ooc["report"]["particles_outside"] == memory["report"]["particles_outside"] > 0
    ours, theirs = _grids(addon, tmp_path / "ooc.vdb"), _grids(addon, tmp_path / "memory.vdb")
    assert sorted(ours) == sorted(theirs)
    shape = memory["grid"]["shape"]
    for name in theirs:
        vector = name == "velocity"
        a, b = _dense(ours[name], shape, vector), _dense(theirs[name], shape, vector)
        scale = float(np.abs(b).max())
        assert scale > 0
        assert np.abs(a - b).max() <= SPH_GPU_VS_CPU_REL * scale, name  # the ring included
        assert ours[name].activeVoxelCount() <= theirs[name].activeVoxelCount() * 1.001 + 64, name
        assert ours[name].metadata.get("units", "") == theirs[name].metadata.get("units", ""), name
    # The saved scene shows the density from the out-of-core VDB.
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "ooc.blend"))
    (obj,) = [o for o in bpy.data.objects if o.type == "VOLUME"]
    assert bpy.path.abspath(obj.data.filepath) == str(tmp_path / "ooc.vdb")
    assert obj.volviz.field_name == "density"


def test_in_memory_refusal_points_at_the_budget(addon, tmp_path, capsys, monkeypatch):
    snap = write_clustered_snapshot(tmp_path / "snap.hdf5", n=3000)
    memory_budget = addon.core.memory_budget
    monkeypatch.setattr(memory_budget, "available_memory_bytes", lambda: 50 * 2**20)
    code = addon.cli.command_line.main(["resample-sph", str(snap), "--resolution", "256", "--out",
                                        str(tmp_path / "x.vdb")])  # fmt: skip
    assert code == 2
    assert "--memory-budget" in capsys.readouterr().err


def test_other_formats_are_refused_out_of_core_by_name(addon, tmp_path, capsys):
    table = tmp_path / "points.csv"
    table.write_text("x,y,z,h\n0,0,0,0.1\n1,1,1,0.1\n")
    code = addon.cli.command_line.main(["resample-sph", str(table), "--out", str(tmp_path / "x.vdb"),
                                        "--memory-budget", "1G"])  # fmt: skip
    assert code == 2
    err = capsys.readouterr().err
    assert str(table) in err and "HDF5" in err
