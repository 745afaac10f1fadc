"""The preview's slices as planes Cycles renders (Slices to Meshes).

Four semi-transparent slices across the view (a multi-slice view, so drawing them back to
front, as the preview does, is exact), through a volume whose own extinction is zero (the
slices alone show). Cycles renders the slice planes; the oracle is F12 with the VolViz
engine at 8 x 8 rays per pixel, box-averaged (the pixel footprint Cycles integrates):
RMSE within ``SLICE_PLANES_RMSE``. Editing the slices rebuilds the planes.
"""

import math

import numpy as np
import pytest

from tolerances import SLICE_PLANES_RMSE

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

SIZE = (40, 32)
SUPERSAMPLE = 8


def _volume(addon, scene, tmp_path):
    import bpy

    i, j, k = np.meshgrid(np.arange(20), np.arange(16), np.arange(12), indexing="ij")
    field = np.sin(0.4 * i) * np.cos(0.3 * j) + 0.05 * k
    np.save(tmp_path / "waves.npy", field.astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "waves.npy"), use_voxel_size=True, voxel_size=(0.1, 0.08, 0.12), frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    settings = obj.volviz
    settings.preset = "cool_to_warm"
    settings.value_min, settings.value_max = -1.0, 1.5
    for point in settings.extinction_points:
        point.extinction = 0.0  # the volume itself invisible: the slices alone
    settings.slices, settings.slice_axis, settings.slice_count, settings.slice_opacity = "multi", "1", 4, 0.6
    return obj


def _preview_then_cycles(addon, scene, eye_offset):
    """F12 with the VolViz engine at 8 x 8 rays a pixel, box-averaged (the oracle), then Slices
    to Meshes and the same view in Cycles (emission, a black world): (preview, cycles) RGB."""
    import bpy

    from volviz.core.effects import Effects

    centre = np.array([0.95, 0.6, 0.66])
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(centre + eye_offset, centre), *SIZE, math.radians(40), 0.5, 20.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, camera)
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.0, 0.0, 0.0), 1.0)
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = *SIZE, 100 * SUPERSAMPLE
    fine = addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3]
    preview = fine.reshape(SIZE[1], SUPERSAMPLE, SIZE[0], SUPERSAMPLE, 3).mean(axis=(1, 3))
    render.resolution_percentage = 100
    assert bpy.ops.volviz.slice_meshes(hide_volume=True) == {"FINISHED"}
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=True, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=64),
    )
    return preview, addon.addon.bridge.cycles_render.render_cycles(scene)[..., :3]


def test_cycles_renders_the_preview_slices(addon, scene, gpu_info, tmp_path):

    obj = _volume(addon, scene, tmp_path)
    preview, cycles = _preview_then_cycles(addon, scene, (0.5, -3.0, 0.7))
    assert len(addon.addon.bridge.slice_meshes.slices_of(obj)) == 4
    assert preview.max() > 0.3, "the view must show the slices"
    rmse = float(np.sqrt(np.mean((cycles - preview) ** 2)))
    assert rmse < SLICE_PLANES_RMSE, rmse
    obj.volviz.slice_count = 2  # an edit rebuilds the planes
    assert len(addon.addon.bridge.slice_meshes.slices_of(obj)) == 2
    obj.volviz.slices = "none"
    assert addon.addon.bridge.slice_meshes.slices_of(obj) == []


def test_an_oblique_slice_renders_in_cycles_as_in_the_preview(addon, scene, gpu_info, tmp_path):
    """Journey: Add Slice Plane, the Empty turned 30 and 20 degrees, Slices to Meshes: the
    slice polygon Cycles renders equals F12 with the VolViz engine (box-averaged) within
    ``SLICE_PLANES_RMSE``."""
    import bpy

    obj = _volume(addon, scene, tmp_path)
    obj.volviz.slice_opacity = 1.0
    assert bpy.ops.volviz.add_slice_plane() == {"FINISHED"}
    plane = obj.volviz.slice_plane
    assert obj.volviz.slices == "plane" and plane is not None
    plane.rotation_euler = (math.radians(30), math.radians(20), 0.0)
    bpy.context.view_layer.update()
    preview, cycles = _preview_then_cycles(addon, scene, (1.2, -2.6, 1.6))
    (slice_obj,) = addon.addon.bridge.slice_meshes.slices_of(obj)
    assert 3 <= len(slice_obj.data.vertices) <= 6
    assert preview.max() > 0.3 and (preview.sum(axis=-1) > 0.05).mean() > 0.2, "the view must show the slice"
    rmse = float(np.sqrt(np.mean((cycles - preview) ** 2)))
    assert rmse < SLICE_PLANES_RMSE, rmse
