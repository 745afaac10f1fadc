"""FE mesh import in Blender and on the command line: a Volume with a grid per field,
inactive voxels outside the mesh, the outer surface, bad files leaving the scene as it was."""

import json
import os
import subprocess
from pathlib import Path

import meshio
import numpy as np
import pytest

from fe_meshes import jittered_hexes, linear

ROOT = Path(__file__).resolve().parents[2]


def _write(path, keep=None):
    points, hexes = jittered_hexes(n=4, jitter=0.25, seed=9, keep=keep)
    zero_region = np.where(points[:, 0] < 0.3, 0.0, linear(points))  # exact zeros inside the mesh
    meshio.write(
        path,
        meshio.Mesh(
            points,
            [("hexahedron", hexes)],
            point_data={"f": linear(points), "z": zero_region, "u": np.tile([1.0, 2.0, 2.0], (len(points), 1))},
            cell_data={"id": [np.arange(len(hexes), dtype=float)]},
        ),
    )
    return path


def _counts():
    import bpy

    return {name: len(getattr(bpy.data, name)) for name in ("objects", "volumes", "materials", "meshes")}


def test_operator_makes_a_volume_with_inactive_outside_and_the_surface(addon, scene, tmp_path):
    import bpy

    def outside_hole(c):
        return not np.all(np.abs(c - 0.5) < 0.2)

    path = _write(tmp_path / "part.vtu", keep=outside_hole)
    result = bpy.ops.volviz.import_fe_mesh(filepath=str(path), fields="f,z,u,id", resolution=20, surface=True)
    assert result == {"FINISHED"}
    obj = bpy.data.objects["part"]
    obj.data.grids.load()
    # The fields, and the one mask of where they are defined (the mesh's inside: the preview
    # interpolates within it, tests/gpu/test_holes.py).
    assert sorted(g.name for g in obj.data.grids) == ["f", "id", "u", "volviz__inside", "z"]
    surface = bpy.data.objects["part surface"]
    assert len(surface.data.polygons) == 6 * 16 + 6 * 4  # the outer box and the hole's walls (4x4 cells, 2x2 hole)
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grids, _ = vdb.readAll(bpy.path.abspath(obj.data.filepath))
    by_name = {g.name: g for g in grids}
    # z is exactly 0 on a third of the mesh: those voxels are inside, so active.
    assert _active_in_data(by_name["z"]) == _active_in_data(by_name["f"]) < 20**3
    accessor = by_name["f"].getAccessor()
    assert not accessor.isValueOn((10, 10, 10))  # the hole
    assert accessor.isValueOn((1, 1, 1))


def _active_in_data(grid) -> int:
    """Active voxels of a VolViz grid within its data's box (not its ring of face copies)."""
    lo, hi = (np.asarray(grid[key], dtype=int) for key in ("volviz_data_min", "volviz_data_max"))
    accessor = grid.getConstAccessor()
    return sum(accessor.isValueOn(tuple(int(v) for v in ijk)) for ijk in np.ndindex(*(hi - lo + 1)))


def test_bad_mesh_leaves_the_scene_as_it_was(addon, scene, tmp_path):
    import bpy

    path = tmp_path / "flat.vtu"
    meshio.write(path, meshio.Mesh(np.eye(3), [("triangle", np.array([[0, 1, 2]]))]))
    before = _counts()
    with pytest.raises(RuntimeError, match="no volume cells"):
        bpy.ops.volviz.import_fe_mesh(filepath=str(path), surface=True)
    assert _counts() == before and not (tmp_path / "flat.vdb").exists()
    assert not list(addon.addon.ui.output_paths.output_folder().glob("flat*.vdb"))


def test_resample_fe_command_line(tmp_path):
    path = _write(tmp_path / "mesh.vtu")
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(tmp_path / "home"))
    done = subprocess.run(
        [
            str(ROOT / "volviz"),
            "resample-fe",
            str(path),
            "--out",
            str(tmp_path / "m.vdb"),
            "--resolution",
            "16",
            "--fields",
            "f,u_y,id",
            "--bounds",
            "0.25,0.25,0.25,0.75,0.75,0.5",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert [g["name"] for g in out["grids"]] == ["f", "u_y", "id"]
    assert out["grid"]["shape"] == [16, 16, 8]
    u_y = next(g for g in out["grids"] if g["name"] == "u_y")
    assert u_y["min"] == pytest.approx(2.0) and u_y["max"] == pytest.approx(2.0)
    assert out["report"]["active_voxels"] == 16 * 16 * 8
    bad = subprocess.run(
        [str(ROOT / "volviz"), "resample-fe", str(tmp_path / "none.vtu"), "--out", str(tmp_path / "x.vdb"), "--json"],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert bad.returncode == 2 and "file not found" in bad.stdout


def test_resample_fe_reads_the_exodus_time_step_asked_for(tmp_path):
    from exodus_files import write_exodus

    from fe_meshes import jittered_hexes

    points, hexes = jittered_hexes(n=3, jitter=0.0, seed=2)
    times = [0.0, 0.5, 1.0]
    path = tmp_path / "flow.exo"
    write_exodus(path, points, [("HEX8", hexes)], times, {"T": np.stack([points[:, 0] + 10 * t for t in times])})
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(tmp_path / "home"))
    done = subprocess.run(
        [
            str(ROOT / "volviz"),
            "resample-fe",
            str(path),
            "--out",
            str(tmp_path / "m.vdb"),
            "--resolution",
            "8",
            "--time-step",
            "2",
            "--backend",
            "cpu",
            "--json",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    grid = json.loads(done.stdout.strip().splitlines()[-1])["grids"][0]
    # T = x + 10 t at step 2 (t = 1): voxel centres span x in [1/16, 15/16]
    assert (grid["name"], grid["min"], grid["max"]) == ("T", pytest.approx(10 + 1 / 16), pytest.approx(10 + 15 / 16))


def test_a_mesh_field_added_later_is_the_only_one_converted(addon, scene, tmp_path):
    import bpy

    path = _write(tmp_path / "late.vtu")
    bpy.ops.volviz.import_fe_mesh(filepath=str(path), fields="f", resolution=12)
    obj = bpy.data.objects["late"]
    bpy.context.view_layer.objects.active = obj
    names = [i[0] for i in addon.operators.import_mesh._field_items(None, bpy.context)]
    assert set(names) >= {"f", "z", "u", "u_x", "id"}
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    written = bpy.path.abspath(obj.data.filepath)
    before = read_vdb(written, "f")[0].data.copy()
    assert bpy.ops.volviz.convert_mesh_field(field_name="z") == {"FINISHED"}
    assert obj.volviz.field_name == "z"
    assert sorted(v.field_name for v in read_vdb(written)) == ["f", "z"]
    np.testing.assert_array_equal(read_vdb(written, "f")[0].data, before)
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grids = {g.name: g for g in vdb.readAll(written)[0]}
    assert _active_in_data(grids["z"]) == _active_in_data(grids["f"]) == 12**3  # zeros inside stay active


DVT_HOLE_ABS = 1e-3  # world units (voxel 0.05): a linear field among inside voxels puts the hit exactly


@pytest.mark.gpu
def test_an_imported_mesh_with_a_slot_keeps_its_isosurface_flat_to_the_slot_through_save_and_f12(
    addon, scene, gpu_info, tmp_path
):
    # The user's path for holes in a surface: import a mesh with a slot cut through it
    # (0.25 < x < 0.5) carrying g = y, Distance to Value at 0.5, save, reopen, F12 with the
    # VolViz engine. Looking up +y, every pixel through the mesh meets the plane y = 0.5 at
    # 0.5 - (the volume box's bottom), up to the slot's faces (the field is interpolated
    # among the mesh's voxels: the inside mask read back from the VDB); nothing shows in the
    # slot. Without the mask the field ramps to the slot's 0 within a voxel of its faces and
    # the hit moves up there.
    import bpy

    core = addon.core
    points, hexes = jittered_hexes(n=4, jitter=0.0, keep=lambda c: not 0.25 < c[0] < 0.5)
    path = tmp_path / "slotted.vtu"
    meshio.write(path, meshio.Mesh(points, [("hexahedron", hexes)], point_data={"g": points[:, 1]}))
    assert bpy.ops.volviz.import_fe_mesh(filepath=str(path), fields="g", resolution=20) == {"FINISHED"}
    obj = bpy.data.objects["slotted"]
    obj.volviz.preview_mode, obj.volviz.iso_value = "dvt", 0.5
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "slotted.blend"))
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "slotted.blend"))
    scene = bpy.context.scene
    obj = bpy.data.objects["slotted"]
    assert obj.volviz.preview_mode == "dvt"
    bottom = addon.addon.bridge.volume_object.box_corners(obj)[:, 1].min()  # the drawn box's face
    cam = core.camera.Camera.orthographic(
        core.camera.look_at((0.5, -3.0, 0.5), (0.5, 0.5, 0.5), up=(0, 0, 1)), 60, 60, 1.2, clip_start=0.5, clip_end=10.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    scene.render.film_transparent = True
    image = addon.addon.bridge.render_setup.render_with_engine(scene)
    origins, _ = cam.pixel_centre_rays()
    x, z = origins[..., 0], origins[..., 2]
    rows = (z > 0.02) & (z < 0.98)
    mesh = rows & (((x > 0.01) & (x < 0.249)) | ((x > 0.501) & (x < 0.99)))
    slot = rows & (x > 0.26) & (x < 0.49)
    assert mesh.sum() > 1000 and slot.sum() > 500
    near_faces = mesh & ((np.abs(x - 0.25) < 0.05) | (np.abs(x - 0.5) < 0.05))  # within a voxel
    assert np.abs(image[mesh][:, 0] - (0.5 - bottom)).max() <= DVT_HOLE_ABS
    assert np.abs(image[near_faces][:, 0] - (0.5 - bottom)).max() <= DVT_HOLE_ABS
    assert image[mesh][:, 3].min() == pytest.approx(1.0)
    assert image[slot][:, 3].max() == 0.0
