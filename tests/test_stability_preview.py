"""Hard cases for the preview, each named after what it would break, with the
expected result stated as a bound (the issue #8 stability list, preview part)."""

import math

import numpy as np
import pytest

from tolerances import ANALYTIC_SLAB_ABS
from volviz.addon import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.addon.preview_settings import PreviewSettings
from volviz.addon.volume import Volume, affine_from_voxel_size

pytestmark = pytest.mark.gpu
COLOR = (0.9, 0.5, 0.2)


DEFAULT = PreviewSettings()


def _render(addon, volume, tf, cam, settings=DEFAULT):
    raymarch = addon.gpu_shaders.raymarch
    return raymarch.render_offscreen(raymarch.VolumeResources.create(volume, tf), cam, settings)


def _straight_down(centre, width_m, pixels=16):
    c2w = camera.look_at(np.asarray(centre) + (0, 0, 5.0), centre, up=(0, 1, 0))
    return camera.Camera.orthographic(c2w, pixels, pixels, width_m, clip_start=1.0, clip_end=20.0)


def _assert_sane(image):
    assert np.all(np.isfinite(image)), "NaN or Inf in the image"
    assert image.min() >= 0.0, "negative colour"
    assert image[..., 3].max() <= 1.0 + 1e-6


def test_optical_depth_of_a_million_saturates_without_nan(addon, gpu_info):
    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.25), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 1e6, COLOR)  # tau = 1e6 over the 1 m box
    image = _render(addon, volume, tf, _straight_down((0.375, 0.375, 0.375), 0.8))
    _assert_sane(image)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(COLOR, (16, 16, 3)), atol=1e-6)
    assert np.all(image[..., 3] == 1.0)  # transmittance exactly 0


@pytest.mark.parametrize("step", [1e-7, 1e-4, 10.0])
def test_step_tending_to_zero_or_longer_than_the_volume(addon, gpu_info, step):
    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 3.0, COLOR)
    image = _render(
        addon,
        volume,
        tf,
        _straight_down((0.15, 0.15, 0.15), 0.3),
        PreviewSettings(step_world=step, early_termination=0.0),
    )
    _assert_sane(image)
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, 3.0, 0.4)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (16, 16, 3)), atol=ANALYTIC_SLAB_ABS)


def test_rays_grazing_faces_edges_and_corners(addon, gpu_info):
    # Pixel centres fall exactly on the box's faces, edges and corners (x, y = -0.05
    # and 0.35 are face planes), with rays parallel to z and to the faces.
    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 3.0, COLOR)
    cam = _straight_down((0.15, 0.15, 0.15), 0.8, pixels=16)  # pixel pitch 0.05 m: centres on the faces
    image = _render(addon, volume, tf, cam)
    _assert_sane(image)
    full = raymarch_reference.homogeneous_slab_radiance(COLOR, 3.0, 0.4)
    assert np.all(image[..., :3] <= full + ANALYTIC_SLAB_ABS)


@pytest.mark.parametrize("eye_offset", [0.0, 1e-7])  # on the boundary, and just inside
def test_camera_on_the_boundary_of_the_volume(addon, gpu_info, eye_offset):
    volume = analytic_fields.homogeneous_box((8, 8, 8), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 2.0, COLOR)
    top = 0.75 - eye_offset  # the box's top face is z = 0.75
    cam = camera.Camera.perspective(
        camera.look_at((0.35, 0.35, top), (0.35, 0.35, 0.0), up=(0, 1, 0)),
        8,
        8,
        math.radians(20),
        clip_start=1e-4,
        clip_end=10.0,
    )
    image = _render(addon, volume, tf, cam, PreviewSettings(early_termination=0.0))
    _assert_sane(image)
    # The centre ray runs the whole 0.8 m depth (minus the near clip distance).
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, 2.0, 0.8 - eye_offset)
    np.testing.assert_allclose(image[3:5, 3:5, :3].mean(axis=(0, 1)), expected, atol=2e-3)


@pytest.mark.parametrize("shape", [(1, 1, 1), (1, 6, 6), (6, 1, 6)])
def test_volumes_one_voxel_thick(addon, gpu_info, shape):
    volume = analytic_fields.homogeneous_box(shape, affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 4.0, COLOR)
    centre = volume.index_to_world_points([(np.asarray(shape) - 1) / 2])[0]
    image = _render(addon, volume, tf, _straight_down(centre, 0.05, pixels=4))
    _assert_sane(image)
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, 4.0, 0.1 * shape[2])
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (4, 4, 3)), atol=ANALYTIC_SLAB_ABS)


def test_values_from_1e_minus_30_to_1e30_on_a_log_scale(addon, gpu_info):
    exponents = np.linspace(-30, 30, 8)
    data = (10.0**exponents)[:, None, None] * np.ones((1, 4, 4))
    volume = Volume(data.astype(np.float32), affine_from_voxel_size(0.1))
    tf = transfer_function.TransferFunction(
        (1e-30, 1e30), ((0, (0, 0, 0)), (1, (1, 1, 1))), ((0, 5.0), (1, 5.0)), log_scale=True
    )
    cam = camera.Camera.orthographic(
        camera.look_at((0.35, 0.15, 5), (0.35, 0.15, 0), up=(0, 1, 0)), 8, 4, 0.8, clip_start=1.0, clip_end=20.0
    )
    image = _render(addon, volume, tf, cam)
    _assert_sane(image)
    # Colour = u = (exponent + 30) / 60 at each column's voxel, times the slab opacity.
    opacity = 1 - math.exp(-5.0 * 0.4)
    np.testing.assert_allclose(image[1, :, 0], (exponents + 30) / 60 * opacity, atol=2e-3)


def test_far_from_the_origin_the_image_does_not_move(addon, gpu_info):
    near_origin = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    offset = np.array([1e5, -1e5, 1e5])
    far = Volume(near_origin.data, near_origin.index_to_world + np.pad(offset[:, None], ((0, 1), (3, 0))))
    tf = transfer_function.cool_to_warm((0.0, 1.0), 8.0)

    def view(shift):
        return camera.Camera.perspective(
            camera.look_at(shift + (2.2, -2.9, 1.7), shift + (0, 0, 0)), 32, 32, math.radians(35)
        )

    a = _render(addon, near_origin, tf, view(np.zeros(3)))
    b = _render(addon, far, tf, view(offset))
    _assert_sane(b)
    # float32 world positions at 1e5 would be off by ~0.008 m here (a quarter voxel);
    # marching in volume-local coordinates keeps the image in place.
    assert np.abs(a - b).max() < 2e-3
