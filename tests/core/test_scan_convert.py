"""The CPU scan converter: exact linear fields, convergence order, inside = active,
holes, sub-voxel cells, degenerate and inverted cells (bpy-free)."""

import numpy as np
import pytest

import volviz.core as core
import volviz.core.fe_files  # noqa: F401  (core.fe_files for the helpers)
from fe_meshes import HEX_TO_TETS, HEX_TO_WEDGES, fe_mesh, jittered_hexes, linear, voxel_centres
from tolerances import FE_LINEAR_ABS, FE_LINEAR_LARGE_VALUES_ABS, FE_MIN_ORDER, FE_SUB_VOXEL_MEAN_ABS
from volviz.core.errors import VolVizError
from volviz.core.scan_convert import plan_scan, scan_convert_cpu
from volviz.core.sph_grid import make_grid


def _convert(mesh, fields, resolution=24, bounds=((0, 0, 0), (1, 1, 1))):
    grid = make_grid(np.asarray(bounds[0], float), np.asarray(bounds[1], float), resolution=resolution)
    grids, active, report = scan_convert_cpu(plan_scan(mesh, grid, fields))
    return grids, active, report, grid


def _split(cells, pieces):
    return np.concatenate([cells[:, list(p)] for p in pieces])


@pytest.mark.parametrize("kind", ["hexahedron", "tetra", "wedge", "mixed"])
def test_linear_field_is_exact_at_every_active_voxel(kind):
    # A mixed mesh conforms only where hexahedron faces are planar: no jitter there.
    points, hexes = jittered_hexes(n=5, jitter=0.0 if kind == "mixed" else 0.3, seed=1)
    if kind == "hexahedron":
        cells = {"hexahedron": hexes}
    elif kind == "tetra":
        cells = {"tetra": _split(hexes, HEX_TO_TETS)}
    elif kind == "wedge":
        cells = {"wedge": _split(hexes, HEX_TO_WEDGES)}
    else:
        half = len(hexes) // 2
        cells = {"hexahedron": hexes[:half], "tetra": _split(hexes[half:], HEX_TO_TETS)}
    mesh = fe_mesh(core, points, cells, {"f": linear(points)})
    grids, active, report, grid = _convert(mesh, ["f"])
    assert active.all()  # the mesh fills the unit cube
    assert np.max(np.abs(grids["f"] - linear(voxel_centres(grid)))) < FE_LINEAR_ABS


def test_smooth_field_converges_at_second_order():
    def smooth(x):
        return np.sin(2.0 * x[..., 0]) * np.cos(1.5 * x[..., 1]) + x[..., 2] ** 2

    grid = make_grid(np.zeros(3), np.ones(3), resolution=32)
    exact = smooth(voxel_centres(grid))
    errors = []
    for n in (4, 8, 16):
        points, hexes = jittered_hexes(n=n, jitter=0.2, seed=3)
        mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": smooth(points)})
        grids, active, _ = scan_convert_cpu(plan_scan(mesh, grid, ["f"]))
        errors.append(np.sqrt(np.mean((grids["f"] - exact)[active] ** 2)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders >= FE_MIN_ORDER), (errors, orders)


def test_active_voxels_are_those_inside_and_a_hole_stays_empty():
    """Checked against VTK's own point location (an independent point-in-cell test)."""
    vtk = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkStaticCellLocator

    def outside_hole(c):
        return not np.all(np.abs(c - 0.5) < 0.2)

    points, hexes = jittered_hexes(n=6, jitter=0.3, seed=4, keep=outside_hole)
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": linear(points)})
    grids, active, _, grid = _convert(mesh, ["f"], resolution=30)
    # VTK: the same hexahedra, FindCell at every voxel centre.
    ugrid = vtk.vtkUnstructuredGrid()
    vp = vtkPoints()
    vp.SetData(numpy_to_vtk(points))
    ugrid.SetPoints(vp)
    conn = np.hstack([np.full((len(hexes), 1), 8), hexes]).ravel()
    cells = vtkCellArray()
    cells.ImportLegacyFormat(numpy_to_vtkIdTypeArray(conn.astype(np.int64), deep=True))
    ugrid.SetCells(12, cells)  # VTK_HEXAHEDRON
    locator = vtkStaticCellLocator()
    locator.SetDataSet(ugrid)
    locator.BuildLocator()
    centres = voxel_centres(grid).reshape(-1, 3)
    inside = np.array([locator.FindCell(tuple(c)) >= 0 for c in centres]).reshape(grid.shape)
    assert np.array_equal(active, inside)
    hole = np.all(np.abs(voxel_centres(grid) - 0.5) < 0.1, axis=-1)
    assert hole.any() and not active[hole].any()
    assert np.all(grids["f"][~active] == 0)


def test_one_cell_and_a_cell_far_larger_than_the_domain():
    points = np.array([[-50, -50, -50], [150, -50, -50], [-50, 150, -50], [-50, -50, 150]], float)
    mesh = fe_mesh(core, points, {"tetra": np.array([[0, 1, 2, 3]])}, {"f": linear(points)}, {"id": np.array([7.0])})
    grids, active, report, grid = _convert(mesh, ["f", "id"], resolution=10)
    assert active.all() and np.all(grids["id"] == 7.0)
    assert (
        np.max(np.abs(grids["f"] - linear(voxel_centres(grid)))) < FE_LINEAR_LARGE_VALUES_ABS
    )  # values ~300 in float32


def test_cells_far_smaller_than_a_voxel_still_fill_it():
    points, hexes = jittered_hexes(n=12, jitter=0.2, seed=5, lo=0.4, hi=0.41)  # 1/1200 of a voxel
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": linear(points)})
    grids, active, report, grid = _convert(mesh, ["f"], resolution=10)
    assert report.sub_voxel_cells == len(hexes)
    assert active.sum() == 1
    (v,) = np.argwhere(active)
    assert (
        abs(grids["f"][tuple(v)] - linear(np.full(3, 0.405))) < FE_SUB_VOXEL_MEAN_ABS
    )  # the cells' mean ~ f at their centre


def test_degenerate_inverted_and_tangled_cells_are_counted_and_never_nan():
    points, hexes = jittered_hexes(n=3, jitter=0.1, seed=6)
    hexes = hexes.copy()
    hexes[0] = hexes[0][[0, 3, 2, 1, 4, 7, 6, 5]]  # mirrored numbering: inverted, repaired
    hexes[1, 6] = hexes[1, 0]  # a repeated node: collapsed, split into tetrahedra
    hexes[2, [4, 5, 6, 7]] = hexes[2, [0, 1, 2, 3]]  # zero volume: skipped
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": linear(points)})
    grids, active, report, grid = _convert(mesh, ["f"], resolution=12)
    notes = " ".join(report.notes)
    assert "1 inverted cells renumbered (first: 0)" in notes
    assert "tangled or collapsed cells split into tetrahedra (first: 1" in notes
    assert "degenerate" in notes and np.all(np.isfinite(grids["f"]))
    assert np.max(np.abs(grids["f"] - linear(voxel_centres(grid)))[active]) < FE_LINEAR_ABS


def test_cell_data_is_piecewise_constant_with_the_lowest_cell_winning_ties():
    points, hexes = jittered_hexes(n=2, jitter=0.0)
    ids = np.arange(len(hexes), dtype=float) * 10
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, cell_data={"id": ids})
    # Voxel centres on the shared faces x = 0.5 etc. (grid of 5 with centres 0.1 .. 0.9 has 0.5).
    grids, active, _, grid = _convert(mesh, ["id"], resolution=5)
    assert active.all()
    centres = voxel_centres(grid)
    lowest = (
        (centres[..., 0] > 0.5 + 1e-9) * 40 + (centres[..., 1] > 0.5 + 1e-9) * 20 + (centres[..., 2] > 0.5 + 1e-9) * 10
    )
    assert np.array_equal(grids["id"], lowest.astype(np.float32))


def test_bad_meshes_are_clear_errors(tmp_path):
    import meshio

    path = tmp_path / "surface.vtu"
    meshio.write(path, meshio.Mesh(np.eye(3), [("triangle", np.array([[0, 1, 2]]))]))
    with pytest.raises(VolVizError, match="no volume cells"):
        core.fe_files.read_fe_mesh(path)
    path = tmp_path / "nan.vtu"
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    meshio.write(path, meshio.Mesh(pts, [("tetra", np.array([[0, 1, 2, 3]]))], point_data={"T": [1, np.nan, 2, 3]}))
    with pytest.raises(VolVizError, match="point data 'T' at 1"):
        core.fe_files.read_fe_mesh(path)
    (tmp_path / "junk.vtu").write_text("not xml")
    with pytest.raises(VolVizError, match="not a readable mesh"):
        core.fe_files.read_fe_mesh(tmp_path / "junk.vtu")
