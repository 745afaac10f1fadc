"""The lit preview against converged Cycles: a scene with a sun, a constant world
and anisotropy 0.5, saved and checked through ``volviz check --engine preview`` as a user
runs it; and the check failing when the preview's light is wrong."""

import json

import numpy as np
import pytest

from tolerances import LIT_CHECK_PASS_RMSE_OVER_RANGE, LIT_CHECK_RMSE_OVER_RANGE
from volviz_objects import volviz_volumes

pytestmark = [pytest.mark.cycles]


@pytest.fixture(scope="module")
def lit_blend(addon, tmp_path_factory):
    scenes = addon.addon.bridge.reference_scenes
    return scenes.build_scene(scenes.SCENES["lit_preview"], tmp_path_factory.mktemp("lit-scene"))


def test_the_lit_preview_matches_cycles_within_two_percent(volviz, lit_blend, tmp_path):
    options = ("--engine", "preview", "--spp", "1024", "--runs", "2", "--out", tmp_path, "--json")
    done = volviz("check", lit_blend, *options)
    report = json.loads(done.stdout.strip().splitlines()[-1])
    metrics = report["metrics"]
    assert metrics["image_range"] > 0.3  # the sun lights the blobs
    assert metrics["cycles_noise_below_difference"] or metrics["rmse_over_range"] < LIT_CHECK_RMSE_OVER_RANGE
    assert report["passed"] and metrics["rmse_over_range"] <= LIT_CHECK_PASS_RMSE_OVER_RANGE, metrics
    for name in ("preview.png", "cycles.png", "difference.png", "report.md"):
        assert (tmp_path / name).stat().st_size > 0


def test_the_check_fails_when_the_preview_lights_differently(addon, lit_blend, tmp_path):
    # The same scene with the sun twice as bright for the preview only: the check must see it.
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(lit_blend))
    scene = bpy.context.scene
    check = addon.addon.bridge.lit_check
    sun = next(o for o in scene.objects if o.type == "LIGHT")
    steps = check.lit_check_steps(scene, 64, 2, tmp_path)
    next(steps)  # the preview rendered with the scene's sun
    sun.data.energy *= 2.0  # Cycles then renders a brighter sun than the preview saw
    try:
        while True:
            next(steps)
    except StopIteration as stop:
        report = stop.value
    assert not report["passed"] and report["metrics"]["rmse_over_range"] > 0.02
    assert np.isfinite(report["metrics"]["rmse"])


def test_lit_by_the_scene_is_saved_reopened_and_rendered_with_the_scenes_lights(addon, lit_blend, tmp_path):
    # The user's path: Lighting > Lit by the Scene and the Final quality preset in the panel,
    # saved, reopened, F12 with the VolViz engine. The oracle is the CPU single-scattering
    # integral with the lights the scene was built with (not read back from it).
    import bpy

    from tolerances import LIT_VS_REFERENCE_MAX
    from volviz.core import lit_reference, raymarch_reference
    from volviz.core.lighting import Light, Lights

    bpy.ops.wm.open_mainfile(filepath=str(lit_blend))
    obj = volviz_volumes(bpy.context.scene)[0]
    obj.volviz.lighting = "lit"
    obj.volviz.quality = "final"
    assert obj.volviz.shadow_resolution == 128
    # The oracle integrates post-classified values: the step and classification of one's own.
    obj.volviz.classification, obj.volviz.samples_per_voxel = "post", 8.0
    saved = tmp_path / "lit.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(saved))
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    scene = bpy.context.scene
    obj = volviz_volumes(scene)[0]
    assert (obj.volviz.lighting, obj.volviz.shadow_resolution) == ("lit", 128)
    image = addon.addon.bridge.render_setup.render_with_engine(scene)
    spec = addon.addon.bridge.reference_scenes.SCENES["lit_preview"]
    direction, irradiance = spec.sun
    lights = Lights((Light("sun", direction, irradiance),), world=spec.world, anisotropy=spec.anisotropy)
    volume = addon.addon.bridge.scene_snapshot.placed_volume(obj)
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    cam = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    step = min(volume.voxel_size) / 4
    lighting = lit_reference.single_scattering(volume, tf, lights)
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step, lighting=lighting)
    expected = reference[..., :3] + (1.0 - reference[..., 3:]) * np.asarray(spec.world)
    assert np.abs(expected - np.asarray(spec.world)).max() > 0.1  # the sun lights the blobs
    assert np.abs(image[..., :3] - expected).max() < LIT_VS_REFERENCE_MAX


def test_the_check_refuses_a_scene_it_cannot_answer(volviz, lit_blend, tmp_path):
    # An emission-style volume scatters nothing: the lit preview predicts nothing of it. The
    # error names the object, and nothing is written.
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(lit_blend))
    obj = volviz_volumes(bpy.context.scene)[0]
    obj.volviz.style = "emission"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "emission.blend"))
    out = tmp_path / "check"
    done = volviz("check", tmp_path / "emission.blend", "--engine", "preview", "--out", out, expect=2)
    assert obj.name in done.stderr and "scattering style" in done.stderr
    assert not out.exists()
