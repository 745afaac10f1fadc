"""Every preview mode and effect against analytic values and the CPU reference."""

import itertools
import math

import numpy as np
import pytest

from tolerances import (
    ANALYTIC_SLAB_ABS,
    CLIP_PLANES_NO_CUT_ABS,
    FIRST_HIT_REFERENCE_VOXELS,
    ISO_NORMAL_DEGREES,
    ISO_SURFACE_VOXELS,
    PRE_VS_POST_LINEAR_TF_ABS,
    PREINTEGRATION_ABS,
    PREVIEW_VS_REFERENCE_MAX,
    PROJECTION_ABS,
)
from volviz.core import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.core.preview_settings import PREVIEW_MODES, PreviewSettings, box_clip_planes
from volviz.core.volume import Volume, affine_from_voxel_size

pytestmark = pytest.mark.gpu

GREY = transfer_function.TransferFunction((0.0, 2.0), ((0.0, (0, 0, 0)), (1.0, (1, 1, 1))), ((0.0, 1.0), (1.0, 1.0)))
VOXEL = 0.1


def _render(addon, volume, tf, cam, settings, **kw):
    raymarch = addon.gpu_shaders.raymarch
    return raymarch.render_offscreen(raymarch.VolumeResources.create(volume, tf), cam, settings, **kw)


def _down_z(volume, width_px, height_px, view_width, centre_xy=None):
    """Orthographic view straight down -z over the volume's middle."""
    nx, ny, nz = volume.shape
    centre = volume.index_to_world_points([((nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2)])[0]
    if centre_xy is not None:
        centre[:2] = centre_xy
    c2w = camera.look_at(centre + (0, 0, 10.0), centre, up=(0, 1, 0))
    return camera.Camera.orthographic(c2w, width_px, height_px, view_width, clip_start=1.0, clip_end=30.0)


def _linear_volume():
    i, j, k = np.meshgrid(np.arange(12), np.arange(10), np.arange(16), indexing="ij")
    return Volume((0.2 + 0.03 * i + 0.02 * j + 0.05 * k).astype(np.float32), affine_from_voxel_size(VOXEL))


def _index_xy(cam):
    origins, _ = cam.pixel_centre_rays()
    return origins[..., 0] / VOXEL, origins[..., 1] / VOXEL


@pytest.mark.parametrize("mode, k_of", [("mip", 15.0), ("minip", 0.0), ("average", 7.5)])
def test_projections_of_a_linear_field(addon, gpu_info, mode, k_of):
    # Trilinear interpolation reproduces a linear field; beyond the outer samples the
    # texture clamps, so along z the maximum is f(k = 15), the minimum f(k = 0) and the
    # length-weighted mean over [-1/2, 15 + 1/2] is f(k = 7.5).
    volume = _linear_volume()
    cam = _down_z(volume, 24, 20, 0.8)  # x, y within the samples' span: no clamping there
    image = _render(addon, volume, GREY, cam, PreviewSettings(mode=mode, samples_per_voxel=4.0))
    i, j = _index_xy(cam)
    expected = (0.2 + 0.03 * i + 0.02 * j + 0.05 * k_of) / 2.0  # grey TF: colour = value / 2
    np.testing.assert_allclose(image[..., 0], expected, atol=PROJECTION_ABS)
    assert np.all(image[..., 3] == 1.0)


@pytest.mark.parametrize("mode", ["mip", "minip", "average"])
@pytest.mark.parametrize("top", [1.0, 0.3], ids=["tf over the values", "tf saturating"])
def test_projections_match_the_cpu_reference(addon, gpu_info, mode, top):
    # With the TF's range ending below the brightest values (0.3), MIP rays stop where the
    # colour saturates (MinIP where it bottoms out, at the TF's 0): still the reference's colour.
    volume = analytic_fields.gaussian_blobs((20, 18, 16), size=2.0)
    cam = camera.Camera.perspective(camera.look_at((2.0, -2.6, 1.5), (0, 0, 0)), 32, 28, math.radians(40))
    lo = 0.0 if mode != "minip" or top == 1.0 else 0.05
    tf = transfer_function.TransferFunction((lo, top), ((0.0, (0, 0, 0)), (1.0, (1, 1, 1))), ((0, 1), (1, 1)))
    # A sampled maximum falls short of the true one by ~ f'' ds^2 / 8: fine steps here;
    # what coarse ones cost is the benchmark's business.
    step = min(volume.voxel_size) / 16
    image = _render(addon, volume, tf, cam, PreviewSettings(mode=mode, step_world=step))
    reference = raymarch_reference.project_values(volume, cam, mode, max_step=step / 4)
    seen = ~np.isnan(reference)
    assert seen.sum() > 100
    expected = np.clip((reference[seen] - lo) / (top - lo), 0, 1)
    if top < 1.0 and mode != "average":
        assert np.mean(expected == (1.0 if mode == "mip" else 0.0)) > 0.1  # the TF saturates on many rays
    np.testing.assert_allclose(image[..., 0][seen], expected, atol=PREVIEW_VS_REFERENCE_MAX / (top - lo))


def _sphere(radius=0.6):
    # A box of 2 x 1.6 x 1.8 m in 32 x 40 x 27 voxels: texture space is scaled
    # differently along each axis, so a normal taken through the wrong matrix
    # (M instead of M^-T) tilts.
    shape = np.array([32, 40, 27])
    size = np.array([2.0, 1.6, 1.8])
    affine = affine_from_voxel_size(size / shape, origin=-size / 2 + size / shape / 2)
    p = analytic_fields.grid_points(tuple(shape), affine)
    centre = np.array([0.05, -0.03, 0.02])
    field = radius - np.linalg.norm(p - centre, axis=-1)  # signed distance, > 0 inside
    return Volume(field.astype(np.float32), affine), centre, radius


def _sphere_camera():
    return camera.Camera.orthographic(
        camera.look_at((1.5, -2.0, 1.2), (0, 0, 0)), 48, 48, 1.6, clip_start=0.5, clip_end=10.0
    )


def test_isosurface_lands_on_the_sphere(addon, gpu_info):
    volume, centre, radius = _sphere()
    cam = _sphere_camera()
    tf = transfer_function.constant((-1.0, 1.0), 1.0)
    distance = _render(addon, volume, tf, cam, PreviewSettings(mode="dvt", iso_value=0.0))
    hit = distance[..., 3] > 0
    assert hit.sum() > 500
    # Rebuild the hit points: entry into the box plus the distance the shader reports.
    origins, dirs = cam.pixel_centre_rays()
    lo, hi = volume.world_corners().min(axis=0), volume.world_corners().max(axis=0)
    t_enter, _ = raymarch_reference.ray_box_interval(origins.reshape(-1, 3), dirs.reshape(-1, 3), lo, hi)
    points = origins + (t_enter.reshape(48, 48) + distance[..., 0])[..., None] * dirs
    error = np.abs(np.linalg.norm(points[hit] - centre, axis=-1) - radius)
    assert error.max() < ISO_SURFACE_VOXELS * min(volume.voxel_size)


def test_isosurface_normals_match_the_sphere(addon, gpu_info):
    volume, centre, radius = _sphere()
    cam = _sphere_camera()
    tf = transfer_function.constant((-1.0, 1.0), 1.0)
    normals = _render(addon, volume, tf, cam, PreviewSettings(mode="iso", iso_value=0.0, output_normals=True))
    points, _ = raymarch_reference.first_hit(volume, cam, 0.0)
    hit = (normals[..., 3] > 0) & ~np.isnan(points[..., 0])
    expected = (points[hit] - centre) / np.linalg.norm(points[hit] - centre, axis=-1, keepdims=True)
    cosine = np.clip(np.sum(normals[hit][:, :3] * expected, axis=-1), -1, 1)
    assert np.degrees(np.arccos(cosine)).max() < ISO_NORMAL_DEGREES


def test_cpu_first_hit_reference_lands_on_the_sphere():
    volume, centre, radius = _sphere()
    points, _ = raymarch_reference.first_hit(volume, _sphere_camera(), 0.0)
    hit = ~np.isnan(points[..., 0])
    assert np.abs(np.linalg.norm(points[hit] - centre, axis=-1) - radius).max() < FIRST_HIT_REFERENCE_VOXELS * min(
        volume.voxel_size
    )


def test_composite_error_falls_with_the_step_at_second_order(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 8.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 32, 32, math.radians(35))
    voxel = min(volume.voxel_size)
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=voxel / 64)
    errors = []
    for spv in (0.5, 1.0, 2.0):
        image = _render(addon, volume, tf, cam, PreviewSettings(samples_per_voxel=spv, early_termination=0.0))
        errors.append(np.sqrt(np.mean((image - reference) ** 2)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.5), (errors, orders)


def _homogeneous_slab():
    return analytic_fields.homogeneous_box((10, 10, 8), affine_from_voxel_size(VOXEL), 1.0)


SIGMA, COLOR = 2.0, (0.8, 0.6, 0.3)


def test_opaque_geometry_cuts_the_rays(addon, gpu_info):
    volume = _homogeneous_slab()  # z from -0.05 to 0.75
    cam = _down_z(volume, 20, 20, 0.8)
    tf = transfer_function.constant((0.0, 2.0), SIGMA, COLOR)
    # An opaque square whose top face is at z = 0.3 covers the middle 10 x 10 pixels.
    z_face = 0.3
    origins, _ = cam.pixel_centre_rays()
    face = np.c_[origins[..., :2].reshape(-1, 2), np.full(400, z_face)]
    clip = np.c_[face, np.ones(400)] @ cam.view_projection.T
    depth = np.ones((20, 20))
    inner = np.zeros((20, 20), bool)
    inner[5:15, 5:15] = True
    depth[inner] = (0.5 * clip[:, 2] / clip[:, 3] + 0.5).reshape(20, 20)[inner]
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=0.013), scene_depth=depth)
    full = raymarch_reference.homogeneous_slab_radiance(COLOR, SIGMA, 0.8)
    cut = raymarch_reference.homogeneous_slab_radiance(COLOR, SIGMA, 0.75 - z_face)
    np.testing.assert_allclose(image[inner][:, :3], np.broadcast_to(cut, (100, 3)), atol=ANALYTIC_SLAB_ABS)
    np.testing.assert_allclose(image[~inner][:, :3], np.broadcast_to(full, (300, 3)), atol=ANALYTIC_SLAB_ABS)


def test_clip_planes_cut_the_volume(addon, gpu_info):
    volume = _homogeneous_slab()
    cam = _down_z(volume, 16, 16, 0.8)
    tf = transfer_function.constant((0.0, 2.0), SIGMA, COLOR)
    keep_below = ((0.0, 0.0, -1.0, 0.4),)  # -z + 0.4 >= 0: keeps z <= 0.4
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=0.02, clip_planes=keep_below))
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, SIGMA, 0.4 + 0.05)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (16, 16, 3)), atol=ANALYTIC_SLAB_ABS)
    box = box_clip_planes((0.1, 0.1, 0.0), (0.5, 0.5, 0.6))
    boxed = _render(addon, volume, tf, cam, PreviewSettings(step_world=0.02, clip_planes=box))
    assert np.count_nonzero(boxed[..., 3] > 0) == 64  # 0.4 m of 0.8 m across 16 px: 8 x 8 pixels


def test_effects_that_change_nothing_leave_the_image_identical(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((61, 53, 47), size=2.0)  # not multiples of the brick
    tf = transfer_function.from_relative((0, 1), transfer_function.COOL_TO_WARM, ((0, 0), (0.3, 0), (1, 1)), 8.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 40, 40, math.radians(35))
    resources = addon.gpu_shaders.raymarch.VolumeResources.create(volume, tf)
    occupancy = addon.core.empty_space.occupancy(*addon.core.empty_space.brick_value_ranges(volume.data), tf)
    assert 0.2 < occupancy.mean() < 0.8, "the test needs both empty and occupied bricks"
    del resources
    base = _render(addon, volume, tf, cam, PreviewSettings(empty_skip=False))
    assert base[..., 3].max() > 0.3
    skipped = _render(addon, volume, tf, cam, PreviewSettings(empty_skip=True))
    np.testing.assert_array_equal(skipped, base)  # empty-space skipping: bit for bit
    far_planes = box_clip_planes((-5, -5, -5), (5, 5, 5))
    clipped = _render(addon, volume, tf, cam, PreviewSettings(empty_skip=False, clip_planes=far_planes))
    np.testing.assert_allclose(clipped, base, atol=CLIP_PLANES_NO_CUT_ABS)
    no_geometry = _render(addon, volume, tf, cam, PreviewSettings(empty_skip=False), scene_depth=np.ones((40, 40)))
    np.testing.assert_array_equal(no_geometry, base)
    iso = _render(addon, volume, tf, cam, PreviewSettings(mode="iso", iso_value=0.4, empty_skip=False))
    iso_skipped = _render(addon, volume, tf, cam, PreviewSettings(mode="iso", iso_value=0.4))
    np.testing.assert_array_equal(iso_skipped, iso)


def test_jitter_changes_the_pattern_not_the_integral(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 8.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 40, 40, math.radians(35))
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=0.01)
    settings = PreviewSettings(samples_per_voxel=4.0, jitter=True, early_termination=0.0)
    a = _render(addon, volume, tf, cam, settings, seed=1)
    b = _render(addon, volume, tf, cam, settings, seed=2)
    assert np.abs(a - b).max() > 0
    assert np.abs(a - reference).max() < PREVIEW_VS_REFERENCE_MAX


def test_every_shader_variant_compiles(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    tfs = (GREY, transfer_function.preset("mri", (1e-3, 1.0), 1.0, log_scale=True))
    count = 0
    for mode, jitter, planes, skip, tf, depth in itertools.product(
        PREVIEW_MODES, (False, True), ((), box_clip_planes((0, 0, 0), (1, 1, 1))), (False, True), tfs, (False, True)
    ):
        settings = PreviewSettings(mode=mode, jitter=jitter, clip_planes=planes, empty_skip=skip)
        assert raymarch.shader_for(raymarch.variant_defines(settings, tf, depth)) is not None
        count += 1
    assert count == len(PREVIEW_MODES) * 32


def test_pre_classification_matches_its_cpu_reference(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    tf = transfer_function.from_relative((0, 1), transfer_function.COOL_TO_WARM, ((0, 0), (0.3, 0), (1, 1)), 10.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 32, 32, math.radians(35))
    step = min(volume.voxel_size) / 4
    pre = _render(
        addon, volume, tf, cam, PreviewSettings(step_world=step, pre_classification=True, early_termination=0.0)
    )
    post = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, early_termination=0.0))
    reference = raymarch_reference.integrate_emission_absorption(
        volume, tf, cam, max_step=step / 2, classification="pre"
    )
    assert np.abs(pre - reference).max() < PREVIEW_VS_REFERENCE_MAX
    assert np.abs(pre - post).max() > 10 * PREVIEW_VS_REFERENCE_MAX  # a TF with a kink: they differ


def test_pre_and_post_classification_agree_for_a_linear_tf(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    tf = transfer_function.ramp((0.0, 1.0), 6.0, color=(0.9, 0.5, 0.2))  # linear in the value: commutes
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 32, 32, math.radians(35))
    pre = _render(addon, volume, tf, cam, PreviewSettings(pre_classification=True))
    post = _render(addon, volume, tf, cam, PreviewSettings())
    np.testing.assert_allclose(pre, post, atol=PRE_VS_POST_LINEAR_TF_ABS)


def test_pre_integration_keeps_a_thin_feature_at_large_steps(addon, gpu_info):
    # A field rising linearly along z and a TF that is clear but for a thin band:
    # at two voxels per step the midpoints mostly miss the band; the
    # pre-integrated table, exact for a linear field, does not.
    i, j, k = np.meshgrid(np.arange(8), np.arange(8), np.arange(32), indexing="ij")
    volume = Volume((k / 31.0 + 0.002 * i).astype(np.float32), affine_from_voxel_size(VOXEL))
    tf = transfer_function.merge_bands([transfer_function.FeatureBand(0.5, 0.015, 0.0, 0.3, 1.0)], (0.0, 1.0), 60.0)
    cam = _down_z(volume, 16, 16, 0.6)
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=VOXEL / 64)
    assert reference[..., 3].min() > 0.2, "every ray crosses the band"
    coarse = dict(step_world=2 * VOXEL, early_termination=0.0)
    plain = _render(addon, volume, tf, cam, PreviewSettings(**coarse))
    integrated = _render(addon, volume, tf, cam, PreviewSettings(pre_integration=True, **coarse))
    plain_error = np.abs(plain - reference).max()
    integrated_error = np.abs(integrated - reference).max()
    assert integrated_error < PREINTEGRATION_ABS < plain_error, (integrated_error, plain_error)


def test_without_opacity_correction_the_error_does_not_fall_with_the_step(addon, gpu_info):
    volume = analytic_fields.gaussian_blobs((24, 24, 24), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 8.0)
    cam = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0, 0, 0)), 32, 32, math.radians(35))
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=min(volume.voxel_size) / 64)
    errors = {}
    for correction in (True, False):
        errors[correction] = [
            np.sqrt(
                np.mean(
                    (
                        _render(
                            addon,
                            volume,
                            tf,
                            cam,
                            PreviewSettings(
                                samples_per_voxel=spv, early_termination=0.0, opacity_correction=correction
                            ),
                        )
                        - reference
                    )
                    ** 2
                )
            )
            for spv in (0.5, 1.0, 2.0)
        ]
    assert errors[True][-1] < errors[True][0] / 6  # about second order over two halvings
    assert errors[False][-1] > errors[False][0] / 2  # no convergence: the answer itself is wrong
    assert errors[False][-1] > 10 * errors[True][-1]
