"""Orthogonal slices and the multi-slice view against the analytic field on the plane."""

import numpy as np
import pytest
from test_preview_modes import GREY, _down_z, _index_xy, _linear_volume

from tolerances import FLOAT64_ROUNDING_ABS, PROJECTION_ABS, SLICE_POLYGON_AREA_REL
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
    np.testing.assert_allclose(image[..., 0], expected_rgb, atol=PROJECTION_ABS)
    np.testing.assert_allclose(image[..., 3], expected_alpha, atol=PROJECTION_ABS)


def test_the_slice_reference_interpolates_between_planes():
    data = np.arange(4 * 3 * 8, dtype=np.float32).reshape(4, 3, 8)
    plane = slice_value_image(0.5, data, axis=2)  # index 3.5: halfway between k = 3 and 4
    np.testing.assert_allclose(plane, 0.5 * (data[:, :, 3] + data[:, :, 4]))


def test_object_slice_settings(addon, scene, tmp_path):
    import bpy

    np.save(tmp_path / "g.npy", np.ones((4, 4, 4)))
    bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy"))
    obj = bpy.context.active_object
    object_settings = addon.addon.bridge.object_settings
    assert object_settings.slice_settings_of(obj) is None
    obj.volviz.slices, obj.volviz.slice_count, obj.volviz.slice_opacity = "multi", 3, 0.5
    got, expected = object_settings.slice_settings_of(obj), SliceSettings.multi(2, 3, 0.5)
    assert (got.planes, got.opacity) == (expected.planes, expected.opacity)


@pytest.mark.parametrize("tilt", [0.0, 0.3, -0.55])
def test_an_oblique_slice_samples_the_field_on_its_plane(addon, gpu_info, tilt):
    # The plane z = 0.75 + tilt (x - 0.55) - 0.2 (y - 0.45) through the linear field, seen
    # straight down z: each pixel shows the field where its ray meets the plane (trilinear
    # sampling reproduces a linear field between the outer texel centres).
    volume = _linear_volume()  # 12 x 10 x 16 voxels of 0.1, f = 0.2 + 0.03 i + 0.02 j + 0.05 k
    cam = _down_z(volume, 24, 20, 0.8)
    normal = np.array([-tilt, 0.2, 1.0])
    d = -(0.75 - tilt * 0.55 + 0.2 * 0.45)
    resources = addon.gpu_shaders.raymarch.VolumeResources.create(volume, GREY)
    image = addon.gpu_shaders.slices.render_slices(resources, cam, SliceSettings(oblique=((*normal, d),)))
    i, j = _index_xy(cam)
    x, y = i * 0.1, j * 0.1
    z = -(d + normal[0] * x + normal[1] * y) / normal[2]
    k = z / 0.1
    inside = (k >= 0) & (k <= 15)
    assert inside.sum() > 100
    expected = (0.2 + 0.03 * i + 0.02 * j + 0.05 * k) / 2.0
    np.testing.assert_allclose(image[..., 0][inside], expected[inside], atol=PROJECTION_ABS)
    assert np.all(image[..., 3][inside] == 1.0)


def test_an_oblique_slice_is_cut_to_the_box():
    from volviz.core.slice_settings import box_polygon

    square = box_polygon((0.0, 0.0, 1.0, -0.5))
    assert len(square) == 4 and np.allclose(square[:, 2], 0.5)
    hexagon = box_polygon((1.0, 1.0, 1.0, -1.5))  # the cube's middle cross-section
    assert len(hexagon) == 6
    assert np.allclose(hexagon.sum(axis=1), 1.5) and np.all(
        (hexagon >= -FLOAT64_ROUNDING_ABS) & (hexagon <= 1 + FLOAT64_ROUNDING_ABS)
    )
    # Ordered around the centre: the fan's area is the regular hexagon's, 3 sqrt(3) / 2 s^2, s = sqrt(2) / 2.
    c = hexagon.mean(axis=0)
    pairs = zip(hexagon, np.roll(hexagon, -1, 0), strict=True)
    area = 0.5 * sum(np.linalg.norm(np.cross(a - c, b - c)) for a, b in pairs)
    assert area == pytest.approx(3 * np.sqrt(3) / 4, rel=SLICE_POLYGON_AREA_REL)
    assert len(box_polygon((1.0, 0.0, 0.0, -2.0))) == 0  # misses the box
