"""Orthogonal slices and the multi-slice view against the analytic field on the plane."""

import numpy as np
import pytest
from test_preview_modes import GREY, _down_z, _index_xy, _linear_volume

from tolerances import PROJECTION_ABS
from volviz.core.slice_settings import SliceSettings, slice_value_image

pytestmark = pytest.mark.gpu


@pytest.mark.parametrize("fraction", [0.1, 0.4, 0.77])
def test_a_z_slice_shows_the_field_on_its_plane(addon, gpu_info, fraction):
    volume = _linear_volume()  # f = 0.2 + 0.03 i + 0.02 j + 0.05 k
    cam = _down_z(volume, 24, 20, 0.8)
    slices = addon.gpu_shaders.slices
    resources = addon.gpu_shaders.raymarch.VolumeResources.create(volume, GREY)
    image = slices.render_slices(resources, cam, SliceSettings(((2, fraction),)))
    i, j = _index_xy(cam)
    k = np.clip(fraction * 16 - 0.5, 0, 15)  # texel-centre convention
    np.testing.assert_allclose(image[..., 0], (0.2 + 0.03 * i + 0.02 * j + 0.05 * k) / 2.0, atol=PROJECTION_ABS)
    assert np.all(image[..., 3] == 1.0)


def test_semi_transparent_multi_slices_composite_over_each_other(addon, gpu_info):
    volume = _linear_volume()
    cam = _down_z(volume, 24, 20, 0.8)
    slices = addon.gpu_shaders.slices
    resources = addon.gpu_shaders.raymarch.VolumeResources.create(volume, GREY)
    settings = SliceSettings.multi(axis=2, count=4, opacity=0.3)
    image = slices.render_slices(resources, cam, settings)
    # Seen from +z: the top slice is nearest; "over" from the bottom one up.
    i, j = _index_xy(cam)
    expected_rgb, expected_alpha = 0.0, 0.0
    for _, fraction in sorted(settings.planes, key=lambda p: p[1]):
        k = np.clip(fraction * 16 - 0.5, 0, 15)
        color = (0.2 + 0.03 * i + 0.02 * j + 0.05 * k) / 2.0
        expected_rgb = 0.3 * color + 0.7 * expected_rgb
        expected_alpha = 0.3 + 0.7 * expected_alpha
    np.testing.assert_allclose(image[..., 0], expected_rgb, atol=1e-5)
    np.testing.assert_allclose(image[..., 3], expected_alpha, atol=1e-5)


def test_the_slice_reference_interpolates_between_planes():
    data = np.arange(4 * 3 * 8, dtype=np.float32).reshape(4, 3, 8)
    plane = slice_value_image(0.5, data, axis=2)  # index 3.5: halfway between k = 3 and 4
    np.testing.assert_allclose(plane, 0.5 * (data[:, :, 3] + data[:, :, 4]))


def test_object_slice_settings(addon, scene, tmp_path):
    import bpy

    np.save(tmp_path / "g.npy", np.ones((4, 4, 4)))
    bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy"))
    obj = bpy.context.active_object
    volume_object = addon.addon.volume_object
    assert volume_object.slice_settings_of(obj) is None
    obj.volviz.slices, obj.volviz.slice_count, obj.volviz.slice_opacity = "multi", 3, 0.5
    got, expected = volume_object.slice_settings_of(obj), SliceSettings.multi(2, 3, 0.5)
    assert (got.planes, got.opacity) == (expected.planes, expected.opacity)
