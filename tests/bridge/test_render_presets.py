"""The render presets of a saved scene (``--render-preset``, the films' Draft, Preview and
Final), pressed as F12 in Cycles as saved: Draft and Preview ray-march the volumes (Cycles'
biased mode at one voxel a step: no octree of majorants to build, the ~7 s a Cycles render
of a VolViz volume spends before its first sample), Final is unbiased. Oracle: F12 in the
VolViz engine (the exact preview) over the volume's pixels, within the presets' stated bias
(denoised frames: OpenImageDenoise smooths the noise away, not the mean). ``volviz check``
of a Draft scene still checks Cycles' unbiased volumes, and leaves the scene as saved."""

import json

import numpy as np
import pytest
from test_gallery import volume_bias

from tolerances import DRAFT_PRESET_BIAS

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

SIZE = (96, 72)  # Draft renders at half of it


def _saved(addon, folder, preset):
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (24, 20, 16)), indexing="ij")
    field = np.exp(-(axes[0] ** 2 + 1.5 * axes[1] ** 2 + 0.7 * axes[2] ** 2) * 2.5).astype(np.float32)
    field[16:] *= 0.4  # a step inside, where ray marching's steps show
    np.save(folder / "blob.npy", field)
    blend = folder / f"{preset}.blend"
    command = ["import-grid", str(folder / "blob.npy"), "--voxel-size", "0.02", "--out", str(folder / "blob.vdb")]
    command += ["--blend", str(blend), "--render-engine", "cycles", "--render-preset", preset]
    assert addon.cli.command_line.main(command) == 0
    return blend


def _open(blend):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    return scene


@pytest.mark.parametrize("preset", ["draft", "preview", "final"])
def test_each_preset_renders_as_the_preview_shows(addon, tmp_path, preset):
    scene = _open(_saved(addon, tmp_path, preset))
    assert scene.render.engine == "CYCLES" and scene.cycles.volume_biased == (preset != "final")
    cycles = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    engine = addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3]
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    bias = volume_bias(cycles, engine, world)
    assert abs(bias) <= DRAFT_PRESET_BIAS, f"{preset}: {100 * bias:+.2f} % at {cycles.shape[1]}x{cycles.shape[0]}"


def test_a_draft_scene_is_checked_unbiased_and_left_as_saved(addon, tmp_path):
    blend = _saved(addon, tmp_path, "draft")
    main = addon.cli.command_line.main
    status = main(["check", str(blend), "--resolution", "48", "36", "--out", str(tmp_path / "check")])
    report = json.loads((tmp_path / "check" / "report.json").read_text())
    assert status == 0 and report["verdict"] == "PASS", report["noise_test"]
    scene = _open(blend)
    assert scene.cycles.volume_biased
