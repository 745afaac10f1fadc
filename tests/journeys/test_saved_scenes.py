"""A scene saved by ``import-grid --blend`` renders, as saved, what the preview shows, with the
engine it was saved with (``--render-engine``): the VolViz engine, Cycles set up for the
volume, or EEVEE set up as ``render --engine eevee`` sets it (its froxels fitted again before
each render, at the render's own size). Each is pressed as F12 presses it
(``bpy.ops.render.render``) at 5 % of the saved 1920 x 1080, and compared with
the VolViz engine: Cycles within its noise, EEVEE within its stated bias."""

import numpy as np
import pytest

from tolerances import EEVEE_VOLUME_BIAS

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

PERCENTAGE = 5  # of 1920 x 1080: 96 x 54
SUPERSAMPLE = 4


def _blob(tmp_path):
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (24, 20, 16)), indexing="ij")
    field = np.exp(-(axes[0] ** 2 + 1.5 * axes[1] ** 2 + axes[2] ** 2) * 2.5) * 100.0
    field[:, :, :3] += 30.0  # a face that is not 0: the case a VDB's ring of face copies is for
    np.save(tmp_path / "blob.npy", field.astype(np.float32))
    return tmp_path / "blob.npy"


def _saved(addon, tmp_path, engine):
    import bpy

    blend = tmp_path / f"{engine}.blend"
    # Centimetre voxels: Cycles places every volume about 0.75 mm off in object space (measured on a
    # bare Volume and OpenVDB grid, without VolViz: docs/conventions.md), 0.04 voxel here.
    command = ["import-grid", str(_blob(tmp_path)), "--out", str(tmp_path / f"{engine}.vdb"), "--voxel-size", "0.02"]
    assert addon.cli.command_line.main([*command, "--blend", str(blend), "--render-engine", engine]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    assert (scene.render.resolution_x, scene.render.resolution_y) == (1920, 1080)
    assert scene.view_settings.view_transform == "Standard"
    scene.render.resolution_percentage = PERCENTAGE
    return scene


def _engine_image(addon, scene):
    previous = scene.render.engine
    scene.render.engine = addon.addon.bridge.render_setup.PREVIEW_ENGINE_ID
    scene.render.resolution_percentage = PERCENTAGE * SUPERSAMPLE
    fine = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    scene.render.resolution_percentage = PERCENTAGE
    scene.render.engine = previous
    h, w = fine.shape[0] // SUPERSAMPLE, fine.shape[1] // SUPERSAMPLE
    return fine.reshape(h, SUPERSAMPLE, w, SUPERSAMPLE, 3).mean(axis=(1, 3))


def test_saved_with_the_volviz_engine_f12_is_the_preview(addon, gpu_info, tmp_path):
    scene = _saved(addon, tmp_path, "preview")
    assert scene.render.engine == addon.addon.bridge.render_setup.PREVIEW_ENGINE_ID
    image = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    assert image.shape[:2] == (54, 96) and image.max() > 0.1


def test_saved_with_cycles_f12_is_the_preview_within_noise(addon, gpu_info, tmp_path):
    scene = _saved(addon, tmp_path, "cycles")
    assert scene.render.engine == "CYCLES" and scene.cycles.pixel_filter_type == "BOX"
    engine = _engine_image(addon, scene)
    runs = []
    for seed in range(4):
        scene.cycles.seed = seed  # the saved settings otherwise, F12 as the user presses it
        runs.append(addon.addon.bridge.frame_output.render_still(scene)[..., :3])
    result = addon.reference.noise_statistics.compare_to_deterministic(
        np.array(runs), engine, samples_per_pixel=scene.cycles.samples
    )
    assert result.passed, result.as_dict()


def test_saved_with_eevee_f12_is_the_preview_within_its_bias(addon, gpu_info, tmp_path):
    from test_gallery import volume_bias

    scene = _saved(addon, tmp_path, "eevee")
    assert scene.render.engine == "BLENDER_EEVEE" and scene.volviz_fit_eevee
    assert scene.eevee.volumetric_tile_size == "4"  # fitted at the saved 1920 x 1080 ...
    engine = _engine_image(addon, scene)
    image = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    assert scene.eevee.volumetric_tile_size == "1"  # ... and again at 96 x 54 for this render
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    assert abs(volume_bias(image, engine, world)) <= EEVEE_VOLUME_BIAS
