"""The GPU scan converter (compute shaders on the headless GPU) against the CPU reference."""

import numpy as np
import pytest

from fe_meshes import HEX_TO_TETS, HEX_TO_WEDGES, fe_mesh, jittered_hexes, linear, voxel_centres
from tolerances import FE_GPU_VS_CPU_REL, FE_LINEAR_ABS


def _both(addon, mesh, fields, resolution=20, lo=(0, 0, 0), hi=(1, 1, 1)):
    core = addon.core
    grid = core.sph_grid.make_grid(np.asarray(lo, float), np.asarray(hi, float), resolution=resolution)
    plan = core.scan_convert.plan_scan(mesh, grid, fields)
    cpu = core.scan_convert.scan_convert_cpu(plan)
    gpu = addon.gpu_shaders.scan_convert.scan_convert_gpu(plan)
    return cpu, gpu, grid


@pytest.mark.parametrize("kind", ["hexahedron", "tetra", "wedge", "pyramid"])
def test_gpu_matches_cpu_on_jittered_cells(addon, gpu_info, kind):
    core = addon.core
    points, hexes = jittered_hexes(n=5, jitter=0.3, seed=2)
    if kind == "tetra":
        cells = {"tetra": np.concatenate([hexes[:, list(t)] for t in HEX_TO_TETS])}
    elif kind == "wedge":
        cells = {"wedge": np.concatenate([hexes[:, list(w)] for w in HEX_TO_WEDGES])}
    elif kind == "pyramid":
        # Each hexahedron as six pyramids around an added centre node.
        centre = points[hexes].mean(axis=1)
        apex = np.arange(len(points), len(points) + len(hexes))
        points = np.vstack([points, centre])
        faces = ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7))
        cells = {"pyramid": np.concatenate([np.column_stack([hexes[:, list(f)], apex]) for f in faces])}
    else:
        cells = {"hexahedron": hexes}
    rng = np.random.default_rng(0)
    count = sum(len(c) for c in cells.values())
    mesh = fe_mesh(
        core,
        points,
        cells,
        {"f": linear(points), "v": rng.normal(size=(len(points), 3))},
        {"id": np.arange(count, dtype=float)},
    )
    (cg, ca, cr), (gg, ga, gr), grid = _both(addon, mesh, ["f", "v", "v_y", "id"])
    assert np.array_equal(ca, ga)
    assert cr.active_voxels == gr.active_voxels > 0.9 * ca.size
    for name in cg:
        scale = np.abs(cg[name]).max()
        assert np.abs(gg[name] - cg[name]).max() <= FE_GPU_VS_CPU_REL * scale, name
    assert np.max(np.abs(gg["f"] - linear(voxel_centres(grid)))[ga]) < FE_LINEAR_ABS * 10


def test_gpu_sub_voxel_cells_and_subvolume(addon, gpu_info):
    core = addon.core
    points, hexes = jittered_hexes(n=8, jitter=0.2, seed=7, lo=0.3, hi=0.301)
    big, big_hexes = jittered_hexes(n=4, jitter=0.2, seed=8, lo=0.45, hi=1.0)
    all_points = np.vstack([points, big])
    cells = {"hexahedron": np.vstack([hexes, big_hexes + len(points)])}
    mesh = fe_mesh(core, all_points, cells, {"f": linear(all_points)})
    (cg, ca, cr), (gg, ga, gr), grid = _both(addon, mesh, ["f"], resolution=16, lo=(0.2, 0.2, 0.2), hi=(0.6, 0.5, 0.4))
    assert grid.shape == (16, 12, 8)
    assert np.array_equal(ca, ga) and gr.sub_voxel_cells == cr.sub_voxel_cells == len(hexes)
    assert np.abs(gg["f"] - cg["f"]).max() <= FE_GPU_VS_CPU_REL * np.abs(cg["f"]).max()


def test_gpu_locates_small_cells_far_from_the_grid_origin(addon, gpu_info):
    """Cells of ~2 voxels at index coordinates ~230: float32 residuals in absolute coordinates
    (~1e-5 voxel) would fail the Newton tolerance and leave voxels out."""
    core = addon.core
    points, hexes = jittered_hexes(n=12, jitter=0.25, seed=12, lo=0.85, hi=0.95)
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": linear(points)})
    (cg, ca, cr), (gg, ga, gr), grid = _both(addon, mesh, ["f"], resolution=256)
    assert ca.sum() > 10000
    assert np.array_equal(ca, ga)


@pytest.mark.parametrize("kind", ["hexahedron", "tetra"])
def test_gpu_voxels_on_shared_faces_go_to_the_lowest_cell_for_every_field(addon, gpu_info, kind):
    # An unjittered mesh whose faces pass exactly through voxel centres: those voxels are
    # claimed by two or more cells, and the lowest cell's value (cell data differs per cell)
    # must win on the GPU as in the CPU reference; six fields take two value groups.
    core = addon.core
    points, hexes = jittered_hexes(n=4, jitter=0.0, seed=1)
    cells = (
        {"hexahedron": hexes}
        if kind == "hexahedron"
        else {"tetra": np.concatenate([hexes[:, list(t)] for t in HEX_TO_TETS])}
    )
    count = sum(len(c) for c in cells.values())
    rng = np.random.default_rng(3)
    mesh = fe_mesh(
        core,
        points,
        cells,
        {"f": linear(points), "v": rng.normal(size=(len(points), 3))},
        {"id": np.arange(count, dtype=float)},
    )
    fields = ["f", "v", "v_x", "v_y", "v_z", "id"]
    (cg, ca, _), (gg, ga, _), grid = _both(addon, mesh, fields, resolution=9, lo=(-1 / 16,) * 3, hi=(1 + 1 / 16,) * 3)
    centres = voxel_centres(grid)
    on_faces = np.any(np.isclose(np.mod(centres, 0.25), 0.0) & (centres > 0) & (centres < 1), axis=-1)
    assert on_faces[ca].sum() > 100  # many ties to break
    assert np.array_equal(ca, ga)
    np.testing.assert_array_equal(gg["id"], cg["id"])  # the lowest cell, exactly
    for name in fields:
        assert np.abs(gg[name] - cg[name]).max() <= FE_GPU_VS_CPU_REL * max(np.abs(cg[name]).max(), 1.0), name


def test_gpu_reads_node_numbers_past_16_bits(addon, gpu_info):
    # The GPU gets each cell's node numbers as two 16-bit halves and the points a texel each,
    # POINT_WIDTH to a row: 70,000 unused points before the mesh's own put every node number
    # past 65,535 and the points on many rows; the result must be the CPU reference's.
    core = addon.core
    points, hexes = jittered_hexes(n=4, jitter=0.3, seed=5)
    unused = np.random.default_rng(4).uniform(-5.0, -4.0, size=(70_000, 3))
    shifted = hexes + len(unused)
    all_points = np.vstack([unused, points])
    mesh = fe_mesh(
        core, all_points, {"hexahedron": shifted}, {"f": linear(all_points)}, {"id": np.arange(len(hexes), dtype=float)}
    )
    (cg, ca, _), (gg, ga, _), _grid = _both(addon, mesh, ["f", "id"], resolution=12, lo=(0, 0, 0), hi=(1, 1, 1))
    assert ca.sum() > 0.9 * ca.size and np.array_equal(ca, ga)
    np.testing.assert_array_equal(gg["id"], cg["id"])
    assert np.abs(gg["f"] - cg["f"]).max() <= FE_GPU_VS_CPU_REL * np.abs(cg["f"]).max()
