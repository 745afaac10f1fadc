"""One look in the viewport and in F12: the preview's emission-absorption against Cycles.

A new volume starts in the emission style, whose Cycles material is the preview's
emission-absorption (colour emitted at the extinction's rate, absorbed by it). On a
rotated volume with anisotropic voxels over a coloured world, F12 with the VolViz engine
(the preview, deterministic; rendered at 4 x 4 rays per pixel and box-averaged, the
pixel footprint Cycles' one-pixel box filter integrates) must agree with independent
Cycles runs within their Monte Carlo noise (``compare_to_deterministic``, the test the
emission check uses against its Dr.Jit reference).
"""

import math

import numpy as np
import pytest

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

SIZE = (40, 32)
SUPERSAMPLE = 4


def test_the_default_look_of_a_rotated_anisotropic_volume_is_cycles(addon, scene, gpu_info, tmp_path):
    import bpy
    from mathutils import Vector

    from volviz.core.effects import Effects

    i, j, k = np.meshgrid(np.arange(20), np.arange(16), np.arange(12), indexing="ij")
    x, y, z = i * 0.1, j * 0.08, k * 0.12
    # Inside the box (below 1e-3 at its faces): at a face the preview holds the last voxel's
    # value to the box's edge, Cycles fades it to the background over the outer half voxel
    # (measured: 0.2 % of the image mean for a blob the box cuts at 0.37 of its peak).
    field = np.exp(-((x - 0.95) ** 2 + (y - 0.6) ** 2 + (z - 0.66) ** 2) / 0.05)
    np.save(tmp_path / "blob.npy", field.astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "blob.npy"), use_voxel_size=True, voxel_size=(0.1, 0.08, 0.12), frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    settings = obj.volviz
    assert settings.style == "emission", "a new volume starts in the look the preview shows"
    settings.preset, settings.max_extinction = "cool_to_warm", 3.0
    settings.samples_per_voxel = 8.0  # the preview's step error well below Cycles' noise
    obj.rotation_euler = (0.3, -0.5, 0.8)
    scene.view_layers[0].update()
    centre = np.array(obj.matrix_world @ Vector((0.95, 0.6, 0.66)))
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(centre + (2.0, -2.6, 1.2), centre), *SIZE, math.radians(40), 0.5, 20.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, camera)
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.1, 0.15, 0.2), 1.0)
    render = scene.render
    render.resolution_x, render.resolution_y, render.resolution_percentage = *SIZE, 100 * SUPERSAMPLE
    fine = addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3]
    preview = fine.reshape(SIZE[1], SUPERSAMPLE, SIZE[0], SUPERSAMPLE, 3).mean(axis=(1, 3))
    render.resolution_percentage = 100
    effects = Effects.for_medium(albedo=0.0, emission=True, environment=True)
    runs = []
    for seed in range(4):
        addon.addon.bridge.cycles_render.configure_cycles(
            scene, effects, addon.addon.bridge.cycles_render.CyclesSettings(samples=32, seed=seed)
        )
        runs.append(addon.addon.bridge.cycles_render.render_cycles(scene)[..., :3])
    assert np.abs(preview - 0.5 * (0.1 + 0.2)).max() > 0.1, "the view must show the volume"
    result = addon.reference.noise_statistics.compare_to_deterministic(np.array(runs), preview)
    assert result.passed, result.as_dict()
