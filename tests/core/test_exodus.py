"""Exodus II meshes: every time step, in classic, 64-bit-offset and netCDF-4 files
written by the netCDF4 library; meshio (through netCDF4) as an independent reader of
the first step; scan conversion of each step exact for a linear field; bad files."""

import numpy as np
import pytest
from exodus_files import write_exodus

import volviz.core as core
import volviz.core.fe_files  # noqa: F401
from fe_meshes import HEX_TO_TETS, jittered_hexes, linear, voxel_centres
from tolerances import FE_LINEAR_ABS
from volviz.core.errors import VolVizError
from volviz.core.exodus import read_exodus
from volviz.core.scan_convert import plan_scan, scan_convert_cpu
from volviz.core.sph_grid import make_grid
from volviz.core.time_series import find_series

TIMES = [0.0, 0.5, 1.25]
FORMATS = ["NETCDF3_CLASSIC", "NETCDF3_64BIT_OFFSET", "NETCDF4"]


def _mesh(n=4):
    """A unit cube in two volume blocks (hexahedra below z = 1/2, tetrahedra above: no
    jitter, so they conform) and one surface block; fields over time."""
    points, hexes = jittered_hexes(n=n, jitter=0.0, seed=3)
    centre_z = points[hexes].mean(axis=1)[:, 2]
    lower, upper = hexes[centre_z < 0.5], hexes[centre_z >= 0.5]
    tets = np.concatenate([upper[:, list(p)] for p in HEX_TO_TETS])
    quads = lower[:, :4]  # bottom faces: a shell block, skipped
    blocks = [("HEX8", lower), ("TETRA", tets), ("SHELL4", quads)]
    nodal = {
        "f": np.stack([linear(points) + 2.0 * t for t in TIMES]),
        "vel_x": np.stack([points[:, 0] * (1 + t) for t in TIMES]),
        "vel_y": np.stack([np.full(len(points), t) for t in TIMES]),
        "vel_z": np.stack([-points[:, 2] for _ in TIMES]),
    }
    elemental = {
        "p": [np.stack([np.arange(len(c)) + 100.0 * b + t for t in TIMES]) for b, (_, c) in enumerate(blocks)],
        "only_hex": [np.stack([np.ones(len(lower)) for _ in TIMES]), None, None],
    }
    return points, blocks, nodal, elemental


@pytest.mark.parametrize("fmt", FORMATS)
def test_every_time_step_is_read_with_its_fields(tmp_path, fmt):
    points, blocks, nodal, elemental = _mesh()
    path = tmp_path / "flow.exo"
    write_exodus(path, points, blocks, TIMES, nodal, elemental, fmt=fmt)
    assert [(s.part, s.time) for s in find_series(path).steps] == [(0, 0.0), (1, 0.5), (2, 1.25)]
    for step, t in enumerate(TIMES):
        notes = []
        mesh = read_exodus(path, time_step=step, notes=notes)
        np.testing.assert_array_equal(mesh.points, points)
        np.testing.assert_array_equal(mesh.cells["hexahedron"], blocks[0][1])
        np.testing.assert_array_equal(mesh.cells["tetra"], blocks[1][1])
        assert mesh.cell_ids["tetra"][0] == len(blocks[0][1])  # global order: block by block
        np.testing.assert_array_equal(mesh.point_data["f"], nodal["f"][step])
        np.testing.assert_array_equal(mesh.point_data["vel"][:, 1], np.full(len(points), t))
        assert "vel" in mesh.field_names() and "vel_x" in mesh.field_names()
        expected_p = np.concatenate([elemental["p"][0][step], elemental["p"][1][step]])
        np.testing.assert_array_equal(mesh.cell_data["p"], expected_p)
        assert "only_hex" not in mesh.cell_data  # not on every volume block
        assert any("only_hex" in n for n in notes) and any("shell4" in n for n in notes)


def test_the_old_nodal_layout_and_quadratic_cells(tmp_path):
    points, hexes = jittered_hexes(n=2, jitter=0.1, seed=5)
    # HEX20: the corners first, then 12 mid-edge nodes (any valid node numbers here).
    hex20 = np.concatenate([hexes, hexes[:, [0, 1, 2, 3, 4, 5, 6, 7, 0, 1, 2, 3]]], axis=1)
    values = np.stack([linear(points) * (1 + t) for t in TIMES])
    path = tmp_path / "old.e"
    write_exodus(path, points, [("HEX20", hex20)], TIMES, {"f": values}, old_nodal_layout=True)
    notes = []
    mesh = read_exodus(path, time_step=2, notes=notes)
    np.testing.assert_array_equal(mesh.cells["hexahedron"], hexes)
    np.testing.assert_array_equal(mesh.point_data["f"], values[2])
    assert any("HEX20" in n and "corner" in n for n in notes)


def test_meshio_reads_the_same_first_step(tmp_path):
    # meshio's Exodus reader (netCDF4 underneath) as an independent reader of step 0.
    import meshio

    points, blocks, nodal, _ = _mesh(n=3)
    path = tmp_path / "m.exo"
    write_exodus(path, points, blocks[:2], TIMES, {"f": nodal["f"]}, fmt="NETCDF3_64BIT_OFFSET")
    theirs = meshio.read(path, file_format="exodus")
    ours = read_exodus(path)
    np.testing.assert_array_equal(ours.points, theirs.points)
    np.testing.assert_array_equal(ours.point_data["f"], theirs.point_data["f"])
    assert [(b.type, len(b.data)) for b in theirs.cells] == [
        ("hexahedron", len(blocks[0][1])),
        ("tetra", len(blocks[1][1])),
    ]
    np.testing.assert_array_equal(ours.cells["tetra"], theirs.cells[1].data)


@pytest.mark.parametrize("step", range(len(TIMES)))
def test_each_step_scan_converts_exactly_for_a_linear_field(tmp_path, step):
    points, blocks, nodal, _ = _mesh(n=4)
    path = tmp_path / "flow.exo"
    write_exodus(path, points, blocks, TIMES, {"f": nodal["f"]})
    mesh = read_exodus(path, time_step=step)
    grid = make_grid(np.zeros(3), np.ones(3), resolution=16)
    grids, active, _report = scan_convert_cpu(plan_scan(mesh, grid, ["f"]))
    assert active.all()
    expected = linear(voxel_centres(grid)) + 2.0 * TIMES[step]
    assert np.max(np.abs(grids["f"] - expected)) < FE_LINEAR_ABS


def test_bad_files_are_clear_errors(tmp_path):
    points, blocks, nodal, _ = _mesh(n=2)
    text = tmp_path / "notes.exo"
    text.write_text("not netCDF")
    with pytest.raises(VolVizError, match="not a netCDF file") as err:
        read_exodus(text)
    assert "notes.exo" in str(err.value)
    path = tmp_path / "flow.exo"
    write_exodus(path, points, blocks[:1], TIMES, {"f": nodal["f"]})
    with pytest.raises(VolVizError, match="time step 3 of 3"):
        read_exodus(path, time_step=3)
    bad_nodes = blocks[0][1].copy()
    bad_nodes[1, 2] = len(points) + 5
    write_exodus(tmp_path / "nodes.exo", points, [("HEX8", bad_nodes)], TIMES)
    with pytest.raises(VolVizError, match="node index out of range") as err:
        read_exodus(tmp_path / "nodes.exo")
    assert "hexahedron cell 1 of block 0" in str(err.value)
    nan = nodal["f"].copy()
    nan[1, 4] = np.nan
    write_exodus(tmp_path / "nan.exo", points, blocks[:1], TIMES, {"f": nan})
    read_exodus(tmp_path / "nan.exo", time_step=0)  # the NaN is in step 1 only
    with pytest.raises(VolVizError, match="not finite") as err:
        read_exodus(tmp_path / "nan.exo", time_step=1)
    assert "point data 'f' at 4" in str(err.value)
    write_exodus(tmp_path / "surface.exo", points, [("SHELL4", blocks[0][1][:, :4])], TIMES)
    with pytest.raises(VolVizError, match="no volume cells"):
        read_exodus(tmp_path / "surface.exo")
    with pytest.raises(VolVizError, match="file not found"):
        read_exodus(tmp_path / "missing.exo")
    assert core.fe_files.fe_time_steps(text) is None  # the series finder leaves the error to the reader
