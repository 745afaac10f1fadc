"""``volviz probe`` as a user runs it: a multilinear field (which trilinear interpolation holds
exactly) probed at points and along a line, from a .npy without starting Blender and from the
VDB an import wrote (through Blender's openvdb), against the polynomial."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np

from tolerances import PROBE_EXACT

ROOT = Path(__file__).resolve().parents[2]
VOXEL = 0.1


def _field(ijk):
    i, j, k = ijk[..., 0], ijk[..., 1], ijk[..., 2]
    return 1.0 + 0.3 * i - 0.2 * j + 0.1 * k + 0.04 * i * j * k


def _run(home, *args):
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(home))
    done = subprocess.run([str(ROOT / "volviz"), *map(str, args)], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_probe_and_profile_equal_the_field_from_a_npy_and_its_vdb(tmp_path):
    shape = (6, 5, 4)
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    grid = tmp_path / "field.npy"
    np.save(grid, _field(ijk).astype(np.float32))
    home = tmp_path / "home"
    points = np.array([[0.13, 0.21, 0.05], [0.47, 0.38, 0.29], [0.0, 0.0, 0.0]])
    at = [arg for p in points for arg in ("--at", ",".join(map(str, p)))]
    report = _run(home, "probe", grid, "--voxel-size", VOXEL, *at, "--json")
    assert not home.exists()  # a .npy is probed without Blender
    np.testing.assert_allclose(report["values"], _field(points / VOXEL), atol=PROBE_EXACT)
    line = _run(home, "probe", grid, "--voxel-size", VOXEL, "--line", "0,0,0", "0.5,0.4,0.3", "--samples", 11,
                "--out", tmp_path / "line.csv", "--json")  # fmt: skip
    t = np.linspace(0, 1, 11)[:, None]
    np.testing.assert_allclose(line["profile"]["values"], _field(t * np.array([5.0, 4.0, 3.0])), atol=PROBE_EXACT)
    assert (tmp_path / "line.csv").read_text().splitlines()[0] == "distance,x,y,z,field"
    vdb = tmp_path / "field.vdb"
    subprocess.run([str(ROOT / "volviz"), "import-grid", grid, "--voxel-size", str(VOXEL), "--out", vdb], check=True,
                   env=dict(os.environ, VOLVIZ_BLENDER_HOME=str(home)), capture_output=True)  # fmt: skip
    from_vdb = _run(home, "probe", vdb, *at, "--json")
    np.testing.assert_allclose(from_vdb["values"], report["values"], atol=PROBE_EXACT)


def test_a_point_outside_the_grid_is_reported_as_outside(tmp_path):
    np.save(tmp_path / "g.npy", np.ones((3, 3, 3), np.float32))
    report = _run(tmp_path / "home", "probe", tmp_path / "g.npy", "--at", "5,5,5", "--json")
    assert report["values"] == [None]
