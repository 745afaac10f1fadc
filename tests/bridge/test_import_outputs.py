"""Where a UI import writes (the artist's path): never beside the source, never over a
file, a saved project's files beside it, an OpenVDB file read where it is; File > Import
holds one VolViz submenu and dropped files run the same imports."""

from pathlib import Path

import numpy as np
import pytest


@pytest.fixture
def cache(addon, tmp_path):
    import bpy

    prefs = bpy.context.preferences.addons[addon.__name__].preferences
    prefs.cache_folder = str(tmp_path / "cache")
    yield tmp_path / "cache"
    prefs.cache_folder = ""


def _import(path, **options):
    import bpy

    assert bpy.ops.volviz.import_grid(filepath=str(path), **options) == {"FINISHED"}
    return bpy.context.active_object


def test_unsaved_imports_go_to_the_cache_folder_with_unique_names(addon, scene, tmp_path, cache):
    import bpy

    source = tmp_path / "src"
    source.mkdir()
    np.save(source / "g.npy", np.linspace(0, 1, 60).reshape(3, 4, 5))
    first, second = _import(source / "g.npy"), _import(source / "g.npy")
    paths = [Path(bpy.path.abspath(o.data.filepath)) for o in (first, second)]
    assert paths == [cache / "g.vdb", cache / "g_2.vdb"] and all(p.is_file() for p in paths)
    assert sorted(p.name for p in source.iterdir()) == ["g.npy"]  # nothing written beside the source
    # An output folder named in the dialog gets a unique name inside it.
    (tmp_path / "out").mkdir()
    third = _import(source / "g.npy", output=str(tmp_path / "out") + "/")
    assert Path(bpy.path.abspath(third.data.filepath)) == tmp_path / "out" / "g.vdb"


def test_a_saved_blend_keeps_its_imports_beside_it(addon, scene, tmp_path, cache):
    import bpy

    np.save(tmp_path / "g.npy", np.linspace(0, 1, 60).reshape(3, 4, 5))
    (tmp_path / "project").mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "project" / "scene.blend"))
    obj = _import(tmp_path / "g.npy")
    assert Path(bpy.path.abspath(obj.data.filepath)) == tmp_path / "project" / "volviz" / "g.vdb"
    assert not cache.exists() or not list(cache.iterdir())


def test_an_openvdb_file_is_read_where_it_is(addon, scene, tmp_path, cache):
    import bpy

    from volviz.core.volume import Volume, affine_from_voxel_size

    data = np.arange(60, dtype=np.float32).reshape(3, 4, 5) + 1.0
    source = tmp_path / "cloud.vdb"
    addon.addon.bridge.vdb_write.write_vdb(source, [Volume(data, affine_from_voxel_size((0.5, 0.5, 0.5)), "density")])
    assert bpy.ops.volviz.import_vdb(filepath=str(source)) == {"FINISHED"}
    obj = bpy.context.active_object
    assert Path(bpy.path.abspath(obj.data.filepath)) == source  # no copy
    assert not cache.exists() or not list(cache.iterdir())
    np.testing.assert_array_equal(addon.addon.bridge.vdb_read.read_vdb(source, "density")[0].data, data)


def test_one_import_submenu_and_dropped_files_run_the_imports(addon, scene, tmp_path, cache):
    import bpy

    menu = bpy.types.VOLVIZ_MT_import
    drawn = []

    class Layout:  # records what the submenu draws
        def operator(self, idname, text=""):
            drawn.append(idname)

        def separator(self):
            pass

    menu.draw(type("Menu", (), {"layout": Layout()})(), bpy.context)
    assert {"volviz.import_grid", "volviz.import_particles", "volviz.import_fe_mesh", "volviz.import_series"} <= set(
        drawn
    )
    handlers = {name: getattr(bpy.types, name) for name in ("VOLVIZ_FH_grid", "VOLVIZ_FH_particles", "VOLVIZ_FH_mesh")}
    assert handlers["VOLVIZ_FH_grid"].bl_import_operator == "volviz.import_grid"
    assert ".nii.gz" in handlers["VOLVIZ_FH_grid"].bl_file_extensions.split(";")
    assert ".vtu" in handlers["VOLVIZ_FH_mesh"].bl_file_extensions.split(";")
    # A drop sets the file path and runs the operator (its dialog confirms; here it executes).
    np.save(tmp_path / "dropped.npy", np.ones((3, 3, 3)))
    category, name = handlers["VOLVIZ_FH_grid"].bl_import_operator.split(".")
    operator = getattr(getattr(bpy.ops, category), name)
    assert operator("EXEC_DEFAULT", filepath=str(tmp_path / "dropped.npy")) == {"FINISHED"}
    assert bpy.context.active_object.name == "dropped"


def test_the_sidebar_has_a_subpanel_per_section(addon, volume_obj):
    import bpy

    children = {
        name: getattr(bpy.types, name)
        for name in ("VOLVIZ_PT_volume_transfer_function", "VOLVIZ_PT_volume_preview", "VOLVIZ_PT_volume_render")
    }
    assert all(panel.bl_parent_id == "VOLVIZ_PT_volume" for panel in children.values())
    assert all(panel.poll(bpy.context) for panel in children.values())  # the imported volume is active
