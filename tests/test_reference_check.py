"""Cycles against Mitsuba within Monte Carlo noise, and the check failing when they differ."""

import json
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from volviz.addon import analytic_fields, camera

pytestmark = [pytest.mark.cycles, pytest.mark.mitsuba]
ROOT = Path(__file__).resolve().parents[1]


def _make_scene(
    addon,
    out,
    world=(1.0, 1.0, 1.0),
    sun=None,
    anisotropy=0.0,
    max_extinction=6.0,
    albedo=None,
    multiple=False,
    point_light=None,
):
    import bpy

    ops = addon.operators
    scene = ops.scene_setup.reset_to_empty_scene()
    field = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    np.save(out / "blobs.npy", field.data)
    result = ops.import_grid.import_grid(
        out / "blobs.npy",
        out / "blobs.vdb",
        voxel_size=field.voxel_size[0],
        origin=field.index_to_world[:3, 3],
        preset="grey_ramp",
        collection=scene.collection,
    )
    obj = bpy.data.objects[result.object_name]
    # The full data range: no clamping, so Cycles' post- and Mitsuba's pre-classification agree.
    obj.volviz.value_min, obj.volviz.value_max = float(field.data.min()), float(field.data.max())
    obj.volviz.max_extinction = max_extinction
    obj.volviz.anisotropy = anisotropy
    obj.volviz.multiple_scattering = multiple
    if albedo is not None:
        for point in obj.volviz.color_points:
            point.color = (albedo, albedo, albedo)
    obj.rotation_euler = (0.3, 0.0, 0.5)  # a rotated object
    cam = camera.Camera.perspective(camera.look_at((2.6, -3.4, 2.0), (0, 0, 0)), 40, 32, math.radians(35))
    ops.scene_setup.add_camera(scene, cam)
    ops.scene_setup.set_world_color(scene, world, 1.0)
    if sun is not None:
        ops.scene_setup.add_sun(scene, *sun)
    if point_light is not None:
        ops.scene_setup.add_point_light(scene, *point_light)
    path = out / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


@pytest.fixture(scope="module")
def blend(addon, tmp_path_factory):
    return _make_scene(addon, tmp_path_factory.mktemp("check-scene"))


# Single, forward scattering (g = 0.8) of a sun behind the volume, no environment.
SUN = ((0.45, -0.65, -0.3), (3.0, 3.0, 3.0))  # backlit: its light travels towards the camera


@pytest.fixture(scope="module")
def sun_blend(addon, tmp_path_factory):
    return _make_scene(
        addon, tmp_path_factory.mktemp("sun-scene"), world=(0.0, 0.0, 0.0), sun=SUN, anisotropy=0.8, max_extinction=10.0
    )


def _open(blend):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    return bpy.context.scene


def test_cycles_and_mitsuba_agree_within_noise(addon, blend, tmp_path):
    report = addon.operators.reference_check.run_check(_open(blend), spp=16, runs=4, out_dir=tmp_path)
    assert report["passed"], report["noise_test"]
    for name in ("cycles.exr", "mitsuba.exr", "difference.exr", "t_score.png", "report.md"):
        assert (tmp_path / name).is_file()


@pytest.mark.parametrize("factor", [2.0, 0.7])
def test_the_check_fails_when_the_density_differs(addon, blend, tmp_path, factor):
    check = addon.operators.reference_check
    scene = _open(blend)
    reference = check.reference_scene_of(scene)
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
    check = addon.operators.reference_check
    scene = _open(sun_blend)
    reference = check.reference_scene_of(scene)
    assert reference.sun is not None and reference.anisotropy == pytest.approx(0.8)
    np.testing.assert_allclose(reference.sun.direction, np.array(SUN[0]) / np.linalg.norm(SUN[0]), atol=1e-6)
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path)
    assert report["passed"], report["noise_test"]


@pytest.mark.parametrize("wrong", ["phase flipped", "sun irradiance times pi"])
def test_the_check_fails_for_a_wrong_phase_or_light_unit(addon, sun_blend, tmp_path, wrong):
    from dataclasses import replace

    check = addon.operators.reference_check
    scene = _open(sun_blend)
    reference = check.reference_scene_of(scene)
    if wrong == "phase flipped":
        question = replace(reference, anisotropy=-reference.anisotropy)
    else:
        question = replace(
            reference, sun=replace(reference.sun, irradiance=tuple(math.pi * c for c in reference.sun.irradiance))
        )
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path, mitsuba_reference=question)
    assert not report["passed"]


@pytest.mark.parametrize("case", ["multiple scattering under an environment", "optical depth above 50"])
def test_more_reference_scenes_agree(addon, tmp_path, case):
    check = addon.operators.reference_check
    if case.startswith("multiple"):
        path = _make_scene(addon, tmp_path, albedo=0.8, multiple=True, max_extinction=12.0)
    else:
        path = _make_scene(addon, tmp_path, albedo=0.6, max_extinction=400.0)
    scene = _open(path)
    reference = check.reference_scene_of(scene)
    if case.startswith("multiple"):
        assert reference.effects.scattering == "multiple" and reference.effects.mitsuba_max_depth == -1
    else:
        # The densest ray: sigma_max over about the blob's diameter.
        assert reference.tf.max_extinction * 0.3 > 50
    report = check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "check")
    assert report["passed"], report["noise_test"]


def test_the_check_operator_runs_on_the_current_frame(addon, blend, tmp_path):
    import bpy

    _open(blend)
    result = bpy.ops.volviz.reference_check(spp=8, runs=3, directory=str(tmp_path / "ui"))
    assert result == {"FINISHED"}
    assert json.loads((tmp_path / "ui" / "report.json").read_text())["runs"] == 3


def test_a_check_stopped_early_writes_nothing(addon, blend, tmp_path):
    steps = addon.operators.reference_check.check_steps(_open(blend), 4, 3, tmp_path / "stopped")
    assert next(steps) == (1, 6)
    steps.close()  # what a cancelled operator does
    assert not (tmp_path / "stopped").exists()


POINT = ((1.2, -1.5, 1.0), 40.0)  # 40 W, in front of the volume on the camera's side


def test_a_point_light_agrees_and_its_power_unit_is_checked(addon, tmp_path):
    from dataclasses import replace

    check = addon.operators.reference_check
    scene = _open(
        _make_scene(addon, tmp_path, world=(0.0, 0.0, 0.0), point_light=POINT, albedo=0.9, max_extinction=10.0)
    )
    reference = check.reference_scene_of(scene)
    (light,) = reference.points
    np.testing.assert_allclose(light.intensity, [40.0 / check.POINT_POWER_TO_INTENSITY] * 3, rtol=1e-6)
    assert check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "right")["passed"]
    # The other reading of a Blender watt found in the wild, P / (4 pi^2), is pi times darker: reported.
    wrong = replace(reference, points=(replace(light, intensity=tuple(c / math.pi for c in light.intensity)),))
    assert not check.run_check(scene, spp=16, runs=4, out_dir=tmp_path / "wrong", mitsuba_reference=wrong)["passed"]
