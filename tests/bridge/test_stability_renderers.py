"""Hard cases for the final-frame renderers (the stability list, Cycles and
Mitsuba part), each with its expected result stated as a bound.

* albedo exactly 1 in a white furnace: a medium that neither absorbs nor emits, lit by a
  uniform environment of radiance 1, must look exactly like the environment (every
  path's weight is 1), however dense (optical depth ~6 here, many scatterings per path);
  bound: image mean within 2 % of 1 (Russian roulette and Cycles' 64-bounce limit are the
  only departures; measured 0.9997 Cycles, 1.002 Mitsuba), every pixel finite and >= 0.
  Seen red with Cycles limited to 2 bounces and with Mitsuba's albedo at 0.97.
* a very dense medium (optical depth ~1e4 through the blobs): opaque, never NaN,
  never brighter than albedo x environment = 0.8 (single scattering) plus noise.
"""

from __future__ import annotations

import numpy as np
import pytest

from tolerances import (
    OPAQUE_MEDIUM_P99_MAX,
    VALUE_SCALE_MEAN_ABS,
    VALUE_SCALE_NOISE_RATIO,
    WHITE_FURNACE_MEAN_ABS,
    WHITE_FURNACE_MEDIAN_ABS,
)

pytestmark = [pytest.mark.cycles, pytest.mark.mitsuba, pytest.mark.slow]
ENGINES = ("cycles", "mitsuba")


def _open_scene(addon, tmp_path, **spec):
    import bpy

    scenes = addon.addon.bridge.reference_scenes
    path = scenes.build_scene(scenes.SceneSpec(resolution=(24, 20), **spec), tmp_path)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    return bpy.context.scene


def _assert_sane(image):
    assert np.all(np.isfinite(image)), "NaN or Inf in the render"
    assert image.min() >= 0.0, "negative radiance"


@pytest.mark.parametrize("engine", ENGINES)
def test_albedo_one_in_a_white_furnace_is_invisible(addon, tmp_path, engine):
    check = addon.addon.bridge.render_check
    scene = _open_scene(addon, tmp_path, albedo=1.0, multiple=True, max_extinction=20.0)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    assert reference.effects.scattering == "multiple"
    image = check.render_engine(scene, engine, spp=32, reference=reference)
    _assert_sane(image)
    assert abs(image.mean() - 1.0) < WHITE_FURNACE_MEAN_ABS, image.mean()
    assert np.percentile(np.abs(image - 1.0), 50) < WHITE_FURNACE_MEDIAN_ABS


@pytest.mark.parametrize("engine", ENGINES)
def test_a_medium_of_optical_depth_1e4_is_opaque_and_finite(addon, tmp_path, engine):
    check = addon.addon.bridge.render_check
    scene = _open_scene(addon, tmp_path, albedo=0.8, max_extinction=3e4)
    reference = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
    assert reference.tf.max_extinction * 0.5 > 1e4  # sigma_max over about the blob's radius
    image = check.render_engine(scene, engine, spp=16, reference=reference)
    _assert_sane(image)
    # Single scattering of a white sky by albedo 0.8 can return at most 0.8 (plus noise);
    # the background (no volume) is the sky itself, 1.
    hit = image.mean(axis=-1) < 0.99
    assert hit.mean() > 0.2, "the dense blobs should cover part of the view"
    assert image[hit].mean() < 0.8
    assert np.percentile(image[hit], 99) < OPAQUE_MEDIUM_P99_MAX


@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_values_far_from_one_reach_cycles_intact(addon, tmp_path, scale):
    # Blender's volume defaults hand Cycles half floats (largest 65504: SI densities of 1e6
    # overflow to inf) and drop voxels below an absolute 0.001 as empty (densities of 1e-6
    # vanish). Bound: the same blobs scaled by ``scale``, with the TF range scaled alike,
    # differ from the unscaled render by no more than two renders with different seeds do
    # (RMSE within 1.3x, mean within 0.01).
    import bpy

    check = addon.addon.bridge.render_check

    def render(value_scale, seed):
        scene = _open_scene(
            addon, tmp_path / f"s{value_scale:g}", albedo=0.8, max_extinction=6.0, value_scale=value_scale
        )
        obj = addon.addon.bridge.scene_snapshot.volviz_objects(scene)[0]
        assert obj.volviz.value_max > 0.5 * value_scale  # the TF range follows the data
        image = check.render_engine(scene, "cycles", spp=16, seed=seed)
        bpy.ops.wm.read_homefile(use_empty=True)
        return image

    a, b, scaled = render(1.0, 3), render(1.0, 4), render(scale, 3)
    _assert_sane(scaled)
    noise = np.sqrt(np.mean((a - b) ** 2))
    assert np.sqrt(np.mean((scaled - a) ** 2)) < VALUE_SCALE_NOISE_RATIO * noise
    assert abs(scaled.mean() - a.mean()) < VALUE_SCALE_MEAN_ABS
