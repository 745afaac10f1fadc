"""Cycles against Mitsuba within Monte Carlo noise, and the check failing when they differ."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tolerances import BLENDER_MATRIX_REL, FLOAT32_ROUNDING_ABS, FLOAT32_ROUNDING_REL

pytestmark = [pytest.mark.cycles, pytest.mark.mitsuba]
ROOT = Path(__file__).resolve().parents[2]


def _scene(addon, name: str, out) -> Path:
    scenes = addon.addon.bridge.reference_scenes
    return scenes.build_scene(scenes.SCENES[name], out)


@pytest.fixture(scope="module")
def blend(addon, tmp_path_factory):
    return _scene(addon, "environment", tmp_path_factory.mktemp("check-scene"))


@pytest.fixture(scope="module")
def sun_blend(addon, tmp_path_factory):
    return _scene(addon, "sun_forward_g0.8", tmp_path_factory.mktemp("sun-scene"))


def _open(blend):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    return bpy.context.scene


def test_cycles_and_mitsuba_agree_within_noise(addon, blend, tmp_path):
    report = addon.addon.bridge.render_check.run_check(_open(blend), spp=16, runs=4, out_dir=tmp_path)
    assert report["passed"], report["noise_test"]
    # Single scattering is what the scene asks for; multiple scattering, skipped, is priced
    # and would visibly change this bright medium (albedo 1): far above the run-to-run noise.
    (skipped,) = report["skipped"]
    assert skipped["effect"] == "multiple scattering" and skipped["mitsuba_seconds"] > 0
    assert skipped["image_change_rmse"] > 3 * skipped["run_to_run_rmse"]
    assert "multiple scattering" in (tmp_path / "report.md").read_text()
    for name in ("cycles.exr", "mitsuba.exr", "difference.exr", "t_score.png", "report.md"):
        assert (tmp_path / name).is_file()


def test_an_absorbing_medium_skips_scattering_and_loses_nothing(addon, tmp_path):
    # Albedo 0: no scattering is simulated. Simulating it anyway changes the image by no
    # more than the noise between two runs (bound: 1.5x the run-to-run RMSE).
    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "absorbing", tmp_path))
    report = check.run_check(scene, spp=8, runs=3, out_dir=tmp_path / "check")
    assert report["passed"], report["noise_test"]
    assert report["simulated"]["mitsuba_max_depth"] == 1
    assert [c["effect"] for c in report["skipped"]] == ["single scattering", "multiple scattering"]
    for cost in report["skipped"]:
        assert cost["image_change_rmse"] <= 1.5 * cost["run_to_run_rmse"] + 1e-6, cost


@pytest.mark.parametrize("factor", [2.0, 0.7])
def test_the_check_fails_when_the_density_differs(addon, blend, tmp_path, factor):
    check = addon.addon.bridge.render_check
    scene = _open(blend)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    wrong = type(reference)(
        reference.volume, check.scaled_extinction(reference.tf, factor), reference.camera, reference.environment
    )
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path, mitsuba_reference=wrong)
    assert not report["passed"]


def test_check_and_render_from_the_command_line(blend, tmp_path):
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(tmp_path / "home"))

    def volviz(*args):
        done = subprocess.run(
            [str(ROOT / "volviz"), *map(str, args)], capture_output=True, text=True, env=env, timeout=600
        )
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout.strip().splitlines()[-1])

    report = volviz("check", blend, "--spp", "8", "--runs", "3", "--out", tmp_path / "check", "--json")
    assert report["passed"] and (tmp_path / "check" / "report.md").is_file()
    frames = volviz(
        "render",
        blend,
        "--engine",
        "mitsuba",
        "--frames",
        "1-2",
        "--spp",
        "4",
        "--out",
        tmp_path / "frame_##.exr",
        "--json",
    )
    assert [Path(p).name for p in frames["outputs"]["images"]] == ["frame_01.exr", "frame_02.exr"]
    preview = volviz("render", blend, "--engine", "preview", "--out", tmp_path / "preview.png", "--json")
    assert Path(preview["outputs"]["images"][0]).is_file()


def test_forward_scattering_under_a_sun_agrees(addon, sun_blend, tmp_path):
    check = addon.addon.bridge.render_check
    scene = _open(sun_blend)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    assert reference.sun is not None and reference.anisotropy == pytest.approx(0.8)
    sun = addon.addon.bridge.reference_scenes.SCENES["sun_forward_g0.8"].sun
    np.testing.assert_allclose(
        reference.sun.direction, np.array(sun[0]) / np.linalg.norm(sun[0]), atol=FLOAT32_ROUNDING_ABS
    )
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path)
    assert report["passed"], report["noise_test"]


@pytest.mark.parametrize("wrong", ["phase flipped", "sun irradiance times pi"])
def test_the_check_fails_for_a_wrong_phase_or_light_unit(addon, sun_blend, tmp_path, wrong):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(sun_blend)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    if wrong == "phase flipped":
        question = replace(reference, anisotropy=-reference.anisotropy)
    else:
        question = replace(
            reference, sun=replace(reference.sun, irradiance=tuple(math.pi * c for c in reference.sun.irradiance))
        )
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path, mitsuba_reference=question)
    assert not report["passed"]


@pytest.mark.parametrize("name", ["multiple_scattering", "dense_tau_above_50", "anisotropic_voxels"])
def test_more_reference_scenes_agree(addon, tmp_path, name):
    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, name, tmp_path))
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    if name == "multiple_scattering":
        assert reference.effects.scattering == "multiple" and reference.effects.mitsuba_max_depth == -1
    elif name == "anisotropic_voxels":
        spacing = np.linalg.norm(reference.volume.index_to_world[:3, :3], axis=0)  # rotated, so column norms
        np.testing.assert_allclose(spacing / spacing[0], [1.0, 0.8 / 1.3, 0.55 / 1.3], rtol=BLENDER_MATRIX_REL)
    else:
        assert reference.tf.max_extinction * 0.3 > 50  # sigma_max over about the blob's diameter
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "check")
    assert report["passed"], report["noise_test"]


def test_a_point_light_agrees_and_its_power_unit_is_checked(addon, tmp_path):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "point_light_40W", tmp_path))
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    (light,) = reference.points
    power_to_intensity = addon.addon.bridge.scene_lights.POINT_POWER_TO_INTENSITY
    np.testing.assert_allclose(light.intensity, [40.0 / power_to_intensity] * 3, rtol=FLOAT32_ROUNDING_REL)
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    # The other reading of a Blender watt found in the wild, P / (4 pi^2), is pi times darker: reported.
    wrong = replace(reference, points=(replace(light, intensity=tuple(c / math.pi for c in light.intensity)),))
    assert not check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)["passed"]


def test_the_check_operator_runs_on_the_current_frame(addon, blend, tmp_path):
    import bpy

    _open(blend)
    result = bpy.ops.volviz.reference_check(spp=8, runs=3, directory=str(tmp_path / "ui"))
    assert result == {"FINISHED"}
    assert json.loads((tmp_path / "ui" / "report.json").read_text())["runs"] == 3


def test_a_check_stopped_early_writes_nothing(addon, blend, tmp_path):
    steps = addon.addon.bridge.render_check.check_steps(_open(blend), 4, 3, tmp_path / "stopped")
    assert next(steps) == (1, 7)  # 3 runs x 2 renderers + multiple scattering priced
    steps.close()  # what a cancelled operator does
    assert not (tmp_path / "stopped").exists()


def test_a_spot_light_agrees_and_its_cone_angle_and_power_are_checked(addon, tmp_path):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "spot_light_30deg", tmp_path))
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    (spot,) = reference.spots
    assert spot.cutoff == pytest.approx(math.radians(15.0))  # half of Blender's 30 degree Spot Size
    power_to_intensity = addon.addon.bridge.scene_lights.POINT_POWER_TO_INTENSITY
    np.testing.assert_allclose(spot.intensity, [60.0 / power_to_intensity] * 3, rtol=FLOAT32_ROUNDING_REL)
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    for label, wrong_spot in {
        "full angle read as the half angle": replace(spot, cutoff=2 * spot.cutoff),
        "intensity over pi": replace(spot, intensity=tuple(c / math.pi for c in spot.intensity)),
    }.items():
        wrong = replace(reference, spots=(wrong_spot,))
        report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)
        assert not report["passed"], label


def test_a_spot_with_a_soft_edge_is_refused_by_the_check(addon, tmp_path):
    import bpy

    scene = _open(_scene(addon, "spot_light_30deg", tmp_path))
    next(o for o in scene.objects if o.type == "LIGHT").data.spot_blend = 0.2
    with pytest.raises(addon.core.errors.VolVizError, match="Blend 0"):
        addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    assert bpy.context.scene is scene


def test_a_camera_with_depth_of_field_is_refused_by_the_checks(addon, tmp_path):
    # Cycles would blur what Mitsuba's pinhole sensor draws sharp: a failed check that says
    # nothing of the volume. Refused, naming the camera.
    scene = _open(_scene(addon, "spot_light_30deg", tmp_path))
    scene.camera.data.dof.use_dof = True
    with pytest.raises(addon.core.errors.VolVizError, match=f"{scene.camera.name}: has depth of field on"):
        addon.addon.bridge.scene_snapshot.reference_scene_of(scene)


@pytest.mark.parametrize("name", ["area_light_rectangle", "area_light_disk"])
def test_area_lights_agree_and_their_radiance_unit_is_checked(addon, tmp_path, name):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, name, tmp_path))
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    (area,) = reference.areas
    sx, sy = (1.0, 0.5) if name.endswith("rectangle") else (0.8, 0.8)
    a = sx * sy if name.endswith("rectangle") else math.pi * sx * sy / 4
    np.testing.assert_allclose(area.radiance, [60.0 / (math.pi * a)] * 3, rtol=FLOAT32_ROUNDING_REL)
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    # Radiance P / A (without the Lambertian pi) is pi times too bright: reported.
    wrong = replace(reference, areas=(replace(area, radiance=tuple(c * math.pi for c in area.radiance)),))
    assert not check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)["passed"]


def test_an_environment_map_agrees_and_its_orientation_is_checked(addon, tmp_path):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "environment_map", tmp_path))
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    sky = addon.addon.bridge.reference_scenes.gradient_sky()
    np.testing.assert_allclose(
        reference.environment_map, sky, atol=FLOAT32_ROUNDING_ABS
    )  # read back from the saved EXR
    assert reference.environment == (0.0, 0.0, 0.0) and reference.effects.environment
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    # A quarter turn about the vertical (u shifted by 1/4) and the map upside down: reported.
    for label, wrong_map in {
        "quarter turn": np.roll(sky, sky.shape[1] // 4, axis=1),
        "upside down": sky[::-1],
    }.items():
        wrong = replace(reference, environment_map=np.ascontiguousarray(wrong_map))
        report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / label, mitsuba_reference=wrong)
        assert not report["passed"], label


def test_an_emission_style_volume_is_checked_against_the_ea_integrator(addon, tmp_path):
    from dataclasses import replace

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "emission_absorption", tmp_path))
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")
    assert report["passed"], report["noise_test"]
    assert (tmp_path / "right" / "volviz_ea.exr").is_file() and report["method"].startswith("emission")
    question = addon.addon.bridge.scene_snapshot.emission_question(scene)
    brighter = replace(
        question.tf, color_points=tuple((u, tuple(1.1 * c for c in rgb)) for u, rgb in question.tf.color_points)
    )
    for label, wrong in {
        "extinction x2": replace(question, tf=check.scaled_extinction(question.tf, 2.0)),
        "emission x1.1": replace(question, tf=brighter),
    }.items():
        report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)
        assert not report["passed"], label


def test_two_volumes_agree_and_the_second_ones_tf_is_checked(addon, tmp_path):
    # The blobs and a second, smaller volume above them with its own TF; the camera backed
    # off to see both. Mitsuba gets one medium per volume; a wrong extinction on the second
    # alone is reported; overlapping boxes are refused with both names.
    from dataclasses import replace

    import bpy

    check = addon.addon.bridge.render_check
    scene = _open(_scene(addon, "environment", tmp_path))
    scene.camera.location = [1.8 * c for c in scene.camera.location]
    small = np.exp(-np.sum((np.mgrid[0:12, 0:12, 0:12].T - 5.5) ** 2, axis=-1) / 8.0).T
    np.save(tmp_path / "small.npy", small.astype(np.float32))
    result = addon.addon.bridge.import_grid.import_grid(
        tmp_path / "small.npy",
        tmp_path / "small.vdb",
        voxel_size=0.07,
        origin=(-0.385, -0.385, 1.6),
        preset="grey_ramp",
        collection=scene.collection,
    )
    second = bpy.data.objects[result.object_name]
    second.volviz.style = "scattering"  # Mitsuba's media scatter; a new volume starts emitting
    # A linear TF over the whole data range (Mitsuba classifies per voxel, Cycles after
    # interpolation: they agree where the TF is linear over each voxel's span), tinted.
    second.volviz.value_min, second.volviz.value_max = float(small.min()), float(small.max())
    second.volviz.max_extinction = 12.0
    for point in second.volviz.color_points:
        point.color = (0.9, 0.6, 0.3)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    assert len(reference.media) == 2
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    wrong_medium = replace(reference.more_media[0], tf=check.scaled_extinction(reference.more_media[0].tf, 2.0))
    wrong = replace(reference, more_media=(wrong_medium,))
    assert not check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)["passed"]
    second.location = (0.0, 0.0, -1.5)  # into the blobs' box
    with pytest.raises(addon.core.errors.VolVizError, match="overlap"):
        addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
