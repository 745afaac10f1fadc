"""VDB files, the import operator, and a scene left as it was on bad input."""

from pathlib import Path

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_REL, SCALE_BAR_MAGNIFIED_REL, VDB_AFFINE_ABS, VDB_VALUE_ABS
from volviz.core.volume import Volume


def _affine():
    a = np.eye(4)
    a[:3, :3] = [[0.0, -0.3, 0.0], [0.2, 0.0, 0.0], [0.0, 0.0, 0.5]]  # rotated, anisotropic
    a[:3, 3] = (-5.0, 3.0, 12.0)
    return a


def test_vdb_round_trip_keeps_values_and_placement(addon, tmp_path):
    rng = np.random.default_rng(4)
    data = rng.uniform(0.1, 2.0, size=(5, 6, 7)).astype(np.float32)
    path = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "r.vdb", [Volume(data, _affine(), "temperature", "K")])
    (back,) = addon.addon.bridge.vdb_read.read_vdb(path)
    assert back.field_name == "temperature" and back.units == "K"
    np.testing.assert_allclose(back.data, data, atol=VDB_VALUE_ABS)
    np.testing.assert_allclose(back.index_to_world, _affine(), atol=VDB_AFFINE_ABS)


def test_vdb_crops_to_active_voxels_and_the_background_around_them_but_keeps_world_positions(addon, tmp_path):
    """A VDB reads over its active voxels' box and one voxel of the background around it (what
    a renderer interpolates with at the box's faces), within the box of the data VolViz wrote
    (its ring of face copies is no data)."""
    vdb_read = addon.addon.bridge.vdb_read
    vdb_write = addon.addon.bridge.vdb_write
    data = np.zeros((6, 6, 6), np.float32)
    data[2, 3, 4] = 7.0
    data[5, 0, 5] = 2.0  # at the data's corner: no background beyond it
    volume = Volume(data, _affine())
    (back,) = vdb_read.read_vdb(vdb_write.write_vdb(tmp_path / "c.vdb", [volume]))
    assert back.shape == (5, 5, 3)  # voxels 1..5, 0..4, 3..5: grown by one, cut at the data's box
    assert back.data[1, 3, 1] == 7.0 and back.data[4, 0, 2] == 2.0 and back.data.sum() == 9.0
    np.testing.assert_allclose(
        back.index_to_world_points([(1, 3, 1)]), volume.index_to_world_points([(2, 3, 4)]), atol=VDB_AFFINE_ABS
    )
    boxes = vdb_read.read_vdb_box(tmp_path / "c.vdb")
    np.testing.assert_allclose(boxes.drawn, back.unit_box_to_world(), atol=VDB_AFFINE_ABS)
    np.testing.assert_allclose(boxes.data, volume.unit_box_to_world(), atol=VDB_AFFINE_ABS)  # all 6 x 6 x 6
    assert boxes.ring  # the corner voxel's copies beyond the data's faces are not 0


def test_a_vdb_written_elsewhere_reads_with_one_voxel_of_background_around_its_active_voxels(addon, tmp_path):
    """A file without VolViz's data box (written by another tool): the box grows by one voxel of
    the background on every side, so the preview fades its faces as Cycles does."""
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grid = vdb.FloatGrid()
    grid.name = "density"
    grid.copyFromArray(np.full((3, 4, 5), 2.0, np.float32), ijk=(10, 20, 30))
    vdb.write(str(tmp_path / "other.vdb"), grids=[grid])
    (back,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "other.vdb")
    assert back.shape == (5, 6, 7)
    assert back.data[1:-1, 1:-1, 1:-1].min() == 2.0 and back.data.sum() == 2.0 * 60
    np.testing.assert_allclose(back.index_to_world[:3, 3], (9, 19, 29), atol=VDB_AFFINE_ABS)
    boxes = addon.addon.bridge.vdb_read.read_vdb_box(tmp_path / "other.vdb")
    assert boxes.data is None and not boxes.ring


def test_a_vdb_takes_the_users_voxel_size_and_refuses_options_it_would_ignore(addon, tmp_path):
    """import-grid's placement options over an OpenVDB file's own (they were ignored), and a
    format option no OpenVDB file has refused."""
    from volviz.core.errors import VolVizError

    data = np.ones((4, 5, 6), np.float32)
    path = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "v.vdb", [Volume(data, _affine())])
    read_volumes = addon.addon.bridge.import_grid.read_volumes
    (placed,) = read_volumes(path, voxel_size=0.25, origin=(1.0, 2.0, 3.0))
    np.testing.assert_allclose(placed.voxel_size, (0.25,) * 3, atol=VDB_AFFINE_ABS)
    np.testing.assert_allclose(placed.index_to_world[:3, 3], (1.0, 2.0, 3.0), atol=VDB_AFFINE_ABS)
    directions = _affine()[:3, :3] / np.linalg.norm(_affine()[:3, :3], axis=0)
    np.testing.assert_allclose(placed.index_to_world[:3, :3], directions * 0.25, atol=VDB_AFFINE_ABS)
    with pytest.raises(Exception, match="OpenVDB files take no --time-step") as err:
        read_volumes(path, time_step=1)
    assert type(err.value).__name__ == VolVizError.__name__ and str(path) in str(err.value)


def _counts():
    import bpy

    return {name: len(getattr(bpy.data, name)) for name in ("objects", "volumes", "materials", "images")}


def test_import_operator_makes_a_volume_with_a_tf_material(addon, scene, tmp_path):
    import bpy

    np.save(tmp_path / "g.npy", np.linspace(0, 1, 4 * 5 * 6).reshape(4, 5, 6))
    result = bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "g.npy"), use_voxel_size=True, voxel_size=(0.1, 0.1, 0.2)
    )
    assert result == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.type == "VOLUME" and obj.volviz.is_volume
    # Written in the add-on's cache folder (the .blend is not saved), never beside the source.
    written = Path(bpy.path.abspath(obj.data.filepath))
    assert written.is_file() and written.parent != tmp_path and not list(tmp_path.glob("*.vdb"))
    obj.data.grids.load()
    assert [g.name for g in obj.data.grids] == ["g"]
    material = obj.data.materials[0]
    assert any(n.bl_idname == "ShaderNodeVolumePrincipled" for n in material.node_tree.nodes)
    # One source of truth: editing the TF on the object rebuilds the material.
    obj.volviz.max_extinction = 42.0
    scale = next(n for n in material.node_tree.nodes if n.bl_idname == "ShaderNodeMath")
    assert scale.inputs[1].default_value == pytest.approx(42.0)


@pytest.mark.parametrize("content", [b"garbage", None])
def test_bad_input_is_reported_and_leaves_the_scene_as_it_was(addon, scene, tmp_path, content):
    import bpy

    path = tmp_path / "bad.npy"
    if content is None:
        np.save(path, np.array([[[0.0, np.inf]]]))
    else:
        path.write_bytes(content)
    before = _counts()
    with pytest.raises(RuntimeError) as err:
        bpy.ops.volviz.import_grid(filepath=str(path))
    assert str(path) in str(err.value)
    assert _counts() == before
    assert not (tmp_path / "bad.vdb").exists()
    assert not list(addon.addon.ui.output_paths.output_folder().glob("bad*.vdb"))


def test_an_unchecked_library_error_is_an_error_report_and_makes_nothing(addon, scene, tmp_path, monkeypatch):
    """The import operators' last net: an error no reader turned into a VolVizError (here
    raised from inside the read) is reported naming the file, as a VolVizError is, and the
    scene is left as it was."""
    import bpy

    np.save(tmp_path / "g.npy", np.ones((3, 3, 3), np.float32))

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero")
        yield  # a generator, as grid_import_steps is

    monkeypatch.setattr(addon.operators.import_grid, "grid_import_steps", broken)
    before = _counts()
    with pytest.raises(RuntimeError, match="g.npy: unexpected ZeroDivisionError: division by zero"):
        bpy.ops.volviz.import_npy(filepath=str(tmp_path / "g.npy"))
    assert _counts() == before


def test_an_lzw_imagej_stack_imports_as_its_uncompressed_twin_with_a_true_scale_bar(addon, scene, tmp_path):
    # The microscope user's path: File > Import of an LZW-compressed ImageJ hyperstack (what
    # ImageJ and many vendors' exports write), 0.5 x 0.5 um pixels, 2 um between slices.
    # The VDB holds the same voxels, bit for bit, in the same place as the uncompressed
    # stack's import; the voxel is the metadata's, magnified 10^5 x as every voxel under
    # 1 cm is (to 5 cm: OpenVDB and Cycles' placement). The magnification travels in the VDB and on the object, saved
    # and reopened, and the scale bar divides it out: it measures micrometres.
    import bpy
    import tifffile

    stack = (np.random.default_rng(4).random((5, 6, 7)) * 4000).astype(np.uint16)
    for name, compression in (("plain", None), ("lzw", "lzw")):
        tifffile.imwrite(
            tmp_path / f"{name}.tif", stack, imagej=True, compression=compression,
            resolution=(2.0, 2.0), metadata={"spacing": 2.0, "unit": "um", "axes": "ZYX"},
        )  # fmt: skip
    read = {}
    for name in ("plain", "lzw"):
        assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / f"{name}.tif")) == {"FINISHED"}
        obj = bpy.context.active_object
        (read[name],) = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath))
    np.testing.assert_array_equal(read["lzw"].data, read["plain"].data)
    np.testing.assert_array_equal(read["lzw"].index_to_world, read["plain"].index_to_world)
    assert read["lzw"].data.max() == stack.max()
    assert sorted(read["lzw"].voxel_size) == pytest.approx([0.05, 0.05, 0.2], rel=FLOAT32_ROUNDING_REL)
    assert read["lzw"].magnification == 1e5
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "stack.blend"))
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "stack.blend"))
    scene = bpy.context.scene
    obj = bpy.data.objects["lzw"]
    assert obj.volviz.magnification == 1e5
    core = addon.core
    cam = core.camera.Camera.orthographic(core.camera.look_at((0, 0, 1.0), (0, 0, 0), up=(0, 1, 0)), 400, 300, 0.4)
    ((bar, _),) = addon.addon.bridge.legends.legends_for(scene, cam, obj, color_bar=False, scale=True)
    length, label, px = bar.ticks[0]  # true metres: 0.4 world units over 400 px are 4 um
    assert px * 0.4 / 400 / 1e5 == pytest.approx(length, rel=SCALE_BAR_MAGNIFIED_REL)
    assert length == pytest.approx(1e-6) and label == "1 um"
