"""Hard cases for the preview, each named after what it would break, with the
expected result stated as a bound (the stability list, preview part)."""

import math

import numpy as np
import pytest

from tolerances import (
    ANALYTIC_SLAB_ABS,
    CAMERA_INSIDE_SLAB_ABS,
    DENORMAL_VS_ZERO_ABS,
    FAR_FROM_ORIGIN_ABS,
    FLOAT32_ROUNDING_ABS,
    LOG_SCALE_COLOUR_ABS,
)
from volviz.core import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.volume import Volume, affine_from_voxel_size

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
    assert image[..., 3].max() <= 1.0 + FLOAT32_ROUNDING_ABS


def test_optical_depth_of_a_million_saturates_without_nan(addon, gpu_info):
    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.25), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 1e6, COLOR)  # tau = 1e6 over the 1 m box
    image = _render(addon, volume, tf, _straight_down((0.375, 0.375, 0.375), 0.8))
    _assert_sane(image)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(COLOR, (16, 16, 3)), atol=FLOAT32_ROUNDING_ABS)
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
    np.testing.assert_allclose(image[3:5, 3:5, :3].mean(axis=(0, 1)), expected, atol=CAMERA_INSIDE_SLAB_ABS)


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
    np.testing.assert_allclose(image[1, :, 0], (exponents + 30) / 60 * opacity, atol=LOG_SCALE_COLOUR_ABS)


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
    assert np.abs(a - b).max() < FAR_FROM_ORIGIN_ABS


def test_camera_inside_the_volume(addon, gpu_info):
    # The eye at the box's centre looking down: the centre ray starts at the eye, not at
    # the box's far side or its front face. Bound: the slab integral over the remaining
    # 0.4 m within 2e-3.
    volume = analytic_fields.homogeneous_box((8, 8, 8), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 2.0, COLOR)
    cam = camera.Camera.perspective(
        camera.look_at((0.35, 0.35, 0.35), (0.35, 0.35, 0.0), up=(0, 1, 0)), 8, 8, math.radians(20), 1e-4, 10.0
    )
    image = _render(addon, volume, tf, cam, PreviewSettings(early_termination=0.0))
    _assert_sane(image)
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, 2.0, 0.4 - 1e-4)
    np.testing.assert_allclose(image[3:5, 3:5, :3].mean(axis=(0, 1)), expected, atol=CAMERA_INSIDE_SLAB_ABS)


@pytest.mark.parametrize("step", [1e-6, 0.05, 10.0])
def test_opacity_exactly_one_and_exactly_zero_through_the_correction(addon, gpu_info, step):
    # Half the box clear (extinction 0), half at float32's largest extinction: sigma * ds
    # overflows to inf at the long step. Bound: alpha exactly 0 over the clear half and
    # exactly 1 over the dense half, the colour exactly the TF's, never NaN.
    data = np.zeros((8, 4, 4), np.float32)
    data[4:] = 1.0
    volume = Volume(data, affine_from_voxel_size(0.1))
    tf = transfer_function.TransferFunction(
        (0.0, 1.0), ((0.0, COLOR), (1.0, COLOR)), ((0.0, 0.0), (0.5, 0.0), (0.5, 3e38), (1.0, 3e38))
    )
    cam = camera.Camera.orthographic(
        camera.look_at((0.35, 0.15, 5), (0.35, 0.15, 0), up=(0, 1, 0)), 16, 4, 0.8, clip_start=1.0, clip_end=20.0
    )
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, early_termination=0.0))
    _assert_sane(image)
    clear, dense = image[:, 1:6], image[:, 10:15]  # x in [-0.05, 0.25) and [0.45, 0.75)
    assert np.all(clear == 0.0)
    assert np.all(dense[..., 3] == 1.0)
    np.testing.assert_allclose(dense[..., :3], np.broadcast_to(COLOR, dense[..., :3].shape), atol=FLOAT32_ROUNDING_ABS)


def test_float16_input_keeps_its_values_and_range(addon, gpu_info, tmp_path):
    # float16's extremes: its largest value, its smallest normal and subnormal numbers.
    # Bound: the volume holds them exactly (float16 -> float32 is exact) and the preview of
    # a log-scale TF over that range is finite.
    from volviz.core.readers import read_grid

    special = np.array([65504.0, 6.1035e-05, 6e-08, 0.0, 1.0], np.float16)
    data = np.resize(special, (5, 4, 3)).astype(np.float16)
    np.save(tmp_path / "half.npy", data)
    (volume,) = read_grid(tmp_path / "half.npy")
    assert volume.source_dtype == "float16"
    np.testing.assert_array_equal(volume.data, data.astype(np.float32))
    tf = transfer_function.TransferFunction(
        (6e-08, 65504.0), ((0, (0, 0, 0)), (1, (1, 1, 1))), ((0, 2.0), (1, 2.0)), log_scale=True
    )
    centre = volume.index_to_world_points([(np.asarray(data.shape) - 1) / 2])[0]
    _assert_sane(_render(addon, volume, tf, _straight_down(centre, 6.0, pixels=8)))


def test_denormal_values_render_as_zero(addon, gpu_info):
    # float32 subnormals (1e-45 .. 1e-39): the GPU may flush them to zero, numpy keeps them.
    # Bound: the image equals that of an all-zero volume within 1e-6, and is finite, on the
    # GPU and in the CPU reference, on a linear and a log scale.
    tiny = np.geomspace(1.4e-45, 1e-39, 4 * 4 * 4).astype(np.float32).reshape(4, 4, 4)
    assert np.all(tiny < np.finfo(np.float32).tiny) and np.all(tiny > 0)
    denormal = Volume(tiny, affine_from_voxel_size(0.1))
    zero = Volume(np.zeros_like(tiny), affine_from_voxel_size(0.1))
    cam = _straight_down((0.15, 0.15, 0.15), 0.5, pixels=8)
    for tf in (
        transfer_function.ramp((0.0, 1.0), 5.0, COLOR),
        transfer_function.TransferFunction((1e-30, 1.0), ((0, COLOR), (1, COLOR)), ((0, 1.0), (1, 5.0)), True),
    ):
        a, b = _render(addon, denormal, tf, cam), _render(addon, zero, tf, cam)
        _assert_sane(a)
        assert np.abs(a - b).max() < DENORMAL_VS_ZERO_ABS
        ref = raymarch_reference.integrate_emission_absorption(denormal, tf, cam)
        assert np.all(np.isfinite(ref))
        np.testing.assert_allclose(
            ref, raymarch_reference.integrate_emission_absorption(zero, tf, cam), atol=DENORMAL_VS_ZERO_ABS
        )


@pytest.mark.parametrize("gradient", ["central", "texture"])
def test_shading_a_flat_field_with_no_gradient_leaves_it_unlit(addon, gpu_info, gradient):
    # A constant field has no normal anywhere (the gradient texture's scale is 0): no NaN,
    # and the shaded image is the unlit one exactly.
    from volviz.core.lighting import Shading

    volume = analytic_fields.homogeneous_box((6, 6, 6), affine_from_voxel_size(0.2), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 2.0, COLOR)
    cam = _straight_down((0.5, 0.5, 0.5), 1.0)
    shading = Shading(gradient=gradient, gradient_modulation=False)
    shaded = _render(addon, volume, tf, cam, PreviewSettings(shaded=shading))
    _assert_sane(shaded)
    np.testing.assert_array_equal(shaded, _render(addon, volume, tf, cam))


def test_lit_optical_depth_of_a_million_and_a_light_inside_stay_finite(addon, gpu_info):
    # The shadow march stops at tau 30; a point light inside the box sits on a shadow voxel's
    # centre (a zero-length march, a zero distance clamped): finite and bounded. (The lit skin
    # of so dense a medium, 1e-6 m deep, is far thinner than a step: the preview draws it dark,
    # as the CPU reference's midpoint rule does; user-guide.md says so.)
    from volviz.core.lighting import Light, Lights

    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.25), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 1e6, COLOR)
    cam = _straight_down((0.375, 0.375, 0.375), 0.8)
    lights = Lights((Light("sun", (0, 0, -1), 2.0), Light("point", (0.375, 0.375, 0.375), 5.0)), world=(0.2, 0.2, 0.2))
    image = _render(addon, volume, tf, cam, PreviewSettings(lit=lights))
    _assert_sane(image)
    # At most an opaque face lit straight on by the sun, back-scattering, plus the world:
    # albedo x (E p + W).
    assert image[..., :3].max() <= max(COLOR) * (2.0 / (4 * math.pi) + 0.2) + 1e-3
