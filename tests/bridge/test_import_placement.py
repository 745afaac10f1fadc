"""A file's own affine places its voxels in Blender, in the preview and in Cycles.

A NIfTI volume with anisotropic voxels, a rotation, an axis flip (negative
determinant) and an offset origin holds one marked voxel; after the import
operator runs, that voxel is at the expected world point in the Blender
volume's grid transform, and at the expected pixel in the preview and in
Cycles.
"""

import math

import numpy as np
import pytest

from tolerances import BLENDER_MATRIX_ABS, REGISTRATION_PX
from volviz.core import camera
from volviz.core.effects import Effects
from volviz.reference.image_metrics import weighted_centroid

SHAPE = (7, 9, 6)
MARKED = (5, 2, 4)


def _affine():
    c, s = math.cos(math.radians(35)), math.sin(math.radians(35))
    rotation = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    affine = np.eye(4)
    affine[:3, :3] = rotation @ np.diag([-0.2, 0.3, 0.25])  # x flipped: a left-handed index frame
    affine[:3, 3] = (1.5, -0.7, 0.4)
    return affine


@pytest.fixture
def imported(addon, scene, tmp_path):
    import bpy
    import nibabel

    data = np.zeros(SHAPE, np.float32)
    data[MARKED] = 1.0
    image = nibabel.Nifti1Image(data, _affine())
    image.header.set_xyzt_units("meter")  # placed in metres as the affine says (no unit stated: millimetres)
    nibabel.save(image, tmp_path / "marked.nii.gz")
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "marked.nii.gz")) == {"FINISHED"}
    obj = bpy.context.active_object
    target = (_affine() @ (*MARKED, 1.0))[:3]
    cam = camera.Camera.perspective(
        camera.look_at(target + (3.0, -2.5, 2.0), target + (0.3, -0.2, 0.25)), 64, 56, math.radians(30)
    )
    return obj, target, cam, cam.project([target])[0]


def test_the_blender_grid_transform_puts_the_voxel_at_its_world_point(imported):
    obj, target, _, _ = imported
    assert obj.name == "marked"
    obj.data.grids.load()
    grid = obj.data.grids[0]
    index_to_world = np.array(obj.matrix_world) @ np.array(grid.matrix_object)
    np.testing.assert_allclose((index_to_world @ (*MARKED, 1.0))[:3], target, atol=BLENDER_MATRIX_ABS)


@pytest.mark.gpu
def test_the_preview_shows_the_voxel_at_its_pixel(addon, gpu_info, imported):
    obj, _, cam, expected = imported
    obj.volviz.max_extinction = 30.0
    image = addon.addon.bridge.preview_render.render_object_preview(obj, cam)
    assert np.linalg.norm(np.subtract(weighted_centroid(image[..., 3]), expected)) < REGISTRATION_PX


@pytest.mark.cycles
def test_cycles_shows_the_voxel_at_its_pixel(addon, imported):
    import bpy

    obj, _, cam, expected = imported
    scene = bpy.context.scene
    obj.volviz.style = "emission"
    settings = obj.volviz  # white at every value: the voxel's brightness is its extinction's
    addon.addon.bridge.tf_settings.apply_transfer_function(
        settings, addon.core.transfer_function.ramp((settings.value_min, settings.value_max), 30.0)
    )
    addon.addon.bridge.object_material.refresh_material(obj)
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.0, 0.0, 0.0), 0.0)
    effects = Effects(emission=True, environment=False)
    addon.addon.bridge.cycles_render.configure_cycles(
        scene, effects, addon.addon.bridge.cycles_render.CyclesSettings(samples=64)
    )
    image = addon.addon.bridge.cycles_render.render_cycles(scene)
    brightness = image[..., :3].mean(axis=-1)
    assert brightness.max() > 0.2, "the voxel must show"
    assert np.linalg.norm(np.subtract(weighted_centroid(brightness), expected)) < REGISTRATION_PX


BAD_FILES = {
    "truncated raw (.nrrd)": b"NRRD0004\ntype: uint16\ndimension: 3\nsizes: 4 4 4\nencoding: raw\n\n" + b"\0" * 17,
    "header claiming 1e12 voxels": b"NRRD0004\ntype: float\ndimension: 3\nsizes: 10000 10000 10000\nencoding: raw\n\n",
    "not a NIfTI file (.nii)": b"\x00" * 100,
}


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_files_of_any_format_leave_the_scene_as_it_was(addon, scene, tmp_path, name):
    import bpy

    path = tmp_path / ("bad.nii" if "NIfTI" in name else "bad.nrrd")
    path.write_bytes(BAD_FILES[name])
    before = {k: len(getattr(bpy.data, k)) for k in ("objects", "volumes", "materials", "images")}
    with pytest.raises(RuntimeError) as err:
        bpy.ops.volviz.import_grid(filepath=str(path))
    assert str(path) in str(err.value)
    assert {k: len(getattr(bpy.data, k)) for k in before} == before
    assert not (tmp_path / "bad.vdb").exists()
    assert not list(addon.addon.ui.output_paths.output_folder().glob("bad*.vdb"))
