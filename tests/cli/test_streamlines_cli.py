"""``volviz streamlines`` as a user runs it: a rotating particle set resampled with its
velocities kept as a vector grid, lines from a seed plane written as PLY (read back by
Blender's own PLY importer), CSV (they circle the axis) and a .blend (the volume and the
lines); bad input named."""

import json

import numpy as np
import pytest

from tolerances import STREAMLINE_LENGTH_REL, STREAMLINE_RESAMPLED_RADIUS_BY_H

OMEGA = 1.5


@pytest.fixture(scope="module")
def rotating_vdb(volviz, tmp_path_factory):
    folder = tmp_path_factory.mktemp("spin")
    rng = np.random.default_rng(4)
    p = rng.uniform(-1, 1, (24000, 3))
    p = p[np.linalg.norm(p, axis=1) < 1][:8000]
    v = OMEGA * np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], axis=1)
    table = np.column_stack([p, np.full(len(p), 1.0 / len(p)), v])
    np.savetxt(folder / "spin.csv", table, delimiter=",", header="x,y,z,mass,vx,vy,vz", comments="")
    volviz("resample-sph", folder / "spin.csv", "--vectors", "velocity", "--resolution", "32", "--backend", "cpu",
           "--out", folder / "spin.vdb")  # fmt: skip
    return folder / "spin.vdb"


def _report(done) -> dict:
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_lines_written_as_csv_circle_the_axis(volviz, rotating_vdb, tmp_path):
    out = tmp_path / "lines.csv"
    done = volviz("streamlines", rotating_vdb, "--seed-plane", "0,0,0", "1,0,0", "0.5", "--count", "3",
                  "--max-length", "2", "--out", out, "--json")  # fmt: skip
    report = _report(done)
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    header = out.read_text().splitlines()[0].split(",")
    assert header[:6] == ["line", "x", "y", "z", "speed", "arc"] and {"density", "velocity_magnitude"} <= set(header)
    assert report["lines"] == len(np.unique(table[:, 0])) and report["points"] == len(table)
    # The grids' values where the lines are: the magnitude grid read there is the lines' speed
    # (trilinear of |v| against |trilinear v|: close where the flow is not slow).
    fast = table[:, 4] > 0.3
    magnitude = table[fast, header.index("velocity_magnitude")]
    assert np.median(np.abs(magnitude / table[fast, 4] - 1)) < 1e-2
    h = 2.0 / 32 * 2  # two voxels: about the particles' h
    moving = 0
    for k in np.unique(table[:, 0]):
        line = table[table[:, 0] == k]
        radius = np.hypot(line[:, 1], line[:, 2])
        if radius[0] < 0.1:
            continue
        moving += 1
        assert np.ptp(radius) < STREAMLINE_RESAMPLED_RADIUS_BY_H * h
        assert np.ptp(line[:, 3]) < STREAMLINE_RESAMPLED_RADIUS_BY_H * h
        assert abs(line[-1, 5] / 2.0 - 1) < STREAMLINE_LENGTH_REL  # the asked length
    assert moving >= 6


def test_lines_written_as_ply_read_back_in_blender(addon, scene, volviz, rotating_vdb, tmp_path):
    import bpy

    out = tmp_path / "lines.ply"
    # Points that start with a minus sign are values, not options (as a user types them).
    report = _report(volviz("streamlines", rotating_vdb, "--seed-line", "-0.6,0,0", "-0.2,0,0", "--count", "4",
                            "--max-length", "1", "--out", out, "--json"))  # fmt: skip
    assert bpy.ops.wm.ply_import(filepath=str(out)) == {"FINISHED"}
    mesh = bpy.context.active_object.data
    assert len(mesh.vertices) == report["points"] and len(mesh.edges) == report["points"] - report["lines"]


def test_a_blend_holds_the_volume_and_the_lines(addon, volviz, rotating_vdb, tmp_path):
    import bpy

    out = tmp_path / "lines.blend"
    volviz("streamlines", rotating_vdb, "--seed-above", "density", "0.5", "--count", "20", "--max-length", "1",
           "--out", out, "--field", "density", "--radius-by-speed")  # fmt: skip
    bpy.ops.wm.open_mainfile(filepath=str(out))
    kinds = sorted(o.type for o in bpy.data.objects if o.type in ("VOLUME", "CURVES"))
    assert kinds == ["CURVES", "VOLUME"]
    lines = next(o for o in bpy.data.objects if o.type == "CURVES")
    assert addon.addon.bridge.streamline_curves.is_streamlines(lines)  # the VolViz engine draws it
    curves = lines.data
    assert 1 <= len(curves.curves) <= 20
    radius = np.empty(len(curves.points), np.float32)
    curves.attributes["radius"].data.foreach_get("value", radius)
    assert radius.max() > radius.min() > 0  # by speed


def test_bad_input_is_named(volviz, rotating_vdb, tmp_path):
    done = volviz("streamlines", rotating_vdb, "--seed-line", "0,0,0", "1,0,0", "--grid", "B", "--out",
                  tmp_path / "x.ply", expect=2)  # fmt: skip
    assert "spin.vdb" in done.stderr and "no vector grid named 'B'" in done.stderr
    done = volviz("streamlines", rotating_vdb, "--seed-line", "0,0,0", "1,0,0", "--out", tmp_path / "x.obj", expect=2)
    assert "x.obj" in done.stderr and ".ply, .csv, .blend" in done.stderr
    assert "--seed-plane" in volviz("streamlines", "--help").stdout
