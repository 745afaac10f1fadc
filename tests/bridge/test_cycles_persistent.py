"""Cycles keeps its scene between renders (persistent data, set by ``configure_cycles``): a
run of renders that change only the seed or samples reuses its volume octree (about 7 s of
each render of a VolViz volume on 2 cores), and what a user changes between renders still
shows. Oracle: the same render with persistent data off (Cycles syncs the whole scene), to
float precision: a stale octree or material would differ from it by far more."""

import numpy as np
import pytest
from test_import_matrix import _imported

from tolerances import MOVIE_STEPS_DIFFER, PERSISTENT_VS_FRESH_ABS, SEED_MEAN_REL
from volviz_objects import volviz_volumes

pytestmark = [pytest.mark.cycles, pytest.mark.blender]

SIZE = (40, 30)


def _render(addon, scene, seed=0, fresh=False):
    """Cycles at 8 spp; ``fresh``: with persistent data off for this one render."""
    scene.cycles.seed, scene.cycles.samples = seed, 8
    scene.render.use_persistent_data = not fresh
    image = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    scene.render.use_persistent_data = True
    return image


def _cycles_scene(addon, folder, kind):
    scene, _ = _imported(addon, folder, kind)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    addon.addon.bridge.render_setup.set_up_engine(scene, "cycles", seed=0)
    assert scene.render.use_persistent_data
    return scene


def test_a_changed_transfer_function_shows_in_the_next_render(addon, tmp_path):
    scene = _cycles_scene(addon, tmp_path, "grid")
    obj = volviz_volumes(scene)[0]
    before = _render(addon, scene, seed=1)
    again = _render(addon, scene, seed=2)
    assert np.abs(before.mean() - again.mean()) < SEED_MEAN_REL * before.mean() and np.abs(before - again).max() > 0, (
        "another seed: the same picture, other noise"
    )
    settings = obj.volviz
    settings.value_max = settings.value_min + 0.5 * (settings.value_max - settings.value_min)
    kept = _render(addon, scene, seed=1)
    fresh = _render(addon, scene, seed=1, fresh=True)
    assert np.abs(kept - before).mean() > 10 * PERSISTENT_VS_FRESH_ABS, "the narrowed range must change the picture"
    np.testing.assert_allclose(kept, fresh, rtol=0, atol=PERSISTENT_VS_FRESH_ABS)


def test_a_movie_s_next_step_shows_in_the_next_render(addon, tmp_path):
    scene = _cycles_scene(addon, tmp_path, "baked_series")
    scene.frame_set(scene.frame_start)
    first = _render(addon, scene)
    scene.frame_set(scene.frame_end)
    kept = _render(addon, scene)
    fresh = _render(addon, scene, fresh=True)
    assert np.abs(kept - first).mean() > MOVIE_STEPS_DIFFER, "the steps differ by 30 % a step"
    np.testing.assert_allclose(kept, fresh, rtol=0, atol=PERSISTENT_VS_FRESH_ABS)
