"""Opacity correction, transfer functions and the CPU reference integrator against analytic values."""

import math

import numpy as np
import pytest

from tolerances import (
    CAMERA_PX,
    FLOAT32_ROUNDING_REL,
    OPACITY_CLOSED_FORM_REL,
    OPACITY_TINY_REL,
    REFERENCE_SLAB_ABS,
    TF_LUT_CONTROL_POINT_ABS,
)
from volviz.core import analytic_fields, camera, opacity, raymarch_reference, transfer_function
from volviz.core.errors import VolVizError
from volviz.core.volume import affine_from_voxel_size


class TestOpacityCorrection:
    def test_matches_the_closed_form(self):
        a, ds, ds0 = 0.3, 0.7, 0.25
        assert opacity.corrected_opacity(a, ds, ds0) == pytest.approx(
            1 - (1 - a) ** (ds / ds0), rel=OPACITY_CLOSED_FORM_REL
        )

    def test_alpha_exactly_one_and_zero(self):
        assert opacity.corrected_opacity(1.0, 0.1, 1.0) == 1.0
        assert opacity.corrected_opacity(0.0, 5.0, 1.0) == 0.0
        assert opacity.corrected_opacity(1.0, 0.0, 1.0) == 0.0

    def test_tiny_opacity_keeps_its_digits(self):
        # 1 - (1 - 1e-12)^2 cancels to garbage in naive float64; the exact value is 2e-12.
        assert opacity.corrected_opacity(1e-12, 2.0, 1.0) == pytest.approx(2e-12, rel=OPACITY_TINY_REL)

    def test_extinction_round_trip(self):
        sigma = opacity.extinction_from_opacity(0.4, 0.1)
        assert opacity.opacity_from_optical_depth(sigma * 0.1) == pytest.approx(0.4, rel=OPACITY_CLOSED_FORM_REL)
        assert opacity.extinction_from_opacity(1.0, 0.1) == math.inf


class TestTransferFunction:
    def test_lut_reproduces_the_control_points(self):
        tf = transfer_function.cool_to_warm((-2.0, 6.0), 5.0)
        n = len(transfer_function.COOL_TO_WARM)
        lut = tf.lut(n)  # u = i / (n - 1) hits every control point exactly
        for u, rgb in transfer_function.COOL_TO_WARM:
            np.testing.assert_allclose(lut[round(u * (n - 1)), :3], rgb, atol=TF_LUT_CONTROL_POINT_ABS)
        np.testing.assert_allclose(lut[:, 3], 5.0 * np.linspace(0.0, 1.0, n), rtol=FLOAT32_ROUNDING_REL)

    def test_values_outside_the_range_clamp(self):
        tf = transfer_function.ramp((0.0, 1.0), 3.0)
        _, sigma = tf.classify(np.array([-5.0, 0.5, 7.0]))
        np.testing.assert_allclose(sigma, [0.0, 1.5, 3.0])

    @pytest.mark.parametrize(
        "bad",
        [
            dict(value_range=(1.0, 1.0)),
            dict(value_range=(0.0, float("nan"))),
            dict(extinction_points=((0.0, -1.0), (1.0, 1.0))),
            dict(color_points=((0.5, (1, 1, 1)), (0.2, (1, 1, 1)))),
        ],
    )
    def test_bad_transfer_functions_are_refused(self, bad):
        args = dict(
            value_range=(0.0, 1.0),
            color_points=((0.0, (1, 1, 1)), (1.0, (1, 1, 1))),
            extinction_points=((0.0, 0.0), (1.0, 1.0)),
        )
        args.update(bad)
        with pytest.raises(VolVizError, match="transfer function"):
            transfer_function.TransferFunction(**args)


class TestCamera:
    @pytest.mark.parametrize("ortho", [False, True])
    def test_rays_pass_through_their_projected_pixels(self, ortho):
        c2w = camera.look_at((3.0, -2.0, 1.5), (0.1, 0.2, -0.3))
        cam = (
            camera.Camera.orthographic(c2w, 40, 30, 2.5)
            if ortho
            else camera.Camera.perspective(c2w, 40, 30, math.radians(50))
        )
        px, py = np.array([0.5, 13.25, 39.5]), np.array([0.5, 7.75, 29.5])
        origins, dirs = cam.rays(px, py)
        points = origins + 2.7 * dirs
        np.testing.assert_allclose(cam.project(points), np.c_[px, py], atol=CAMERA_PX)

    def test_the_target_projects_to_the_image_centre(self):
        cam = camera.Camera.perspective(camera.look_at((0, -5, 0), (0, 0, 0)), 64, 48, math.radians(40))
        np.testing.assert_allclose(cam.project([(0, 0, 0)]), [[32.0, 24.0]], atol=CAMERA_PX)

    def test_degenerate_look_at_is_refused(self):
        with pytest.raises(VolVizError, match="camera"):
            camera.look_at((0, 0, 1), (0, 0, 0), up=(0, 0, 1))


class TestReferenceIntegrator:
    @pytest.mark.parametrize("max_step", [0.013, 0.1, 5.0])
    def test_homogeneous_slab_seen_straight_on(self, max_step):
        # 10 x 10 x 4 voxels of 0.1 m: the box spans 0.4 m along z.
        affine = affine_from_voxel_size(0.1, (0.0, 0.0, 0.0))
        volume = analytic_fields.homogeneous_box((10, 10, 4), affine, 1.0)
        sigma, color = 2.5, (0.9, 0.5, 0.2)
        tf = transfer_function.constant((0.0, 2.0), sigma, color)
        cam = camera.Camera.orthographic(camera.look_at((0.45, 0.45, 3.0), (0.45, 0.45, 0.0), up=(0, 1, 0)), 8, 8, 0.6)
        image = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=max_step)
        expected = raymarch_reference.homogeneous_slab_radiance(color, sigma, 0.4)
        np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (8, 8, 3)), atol=REFERENCE_SLAB_ABS)
        np.testing.assert_allclose(image[..., 3], 1 - math.exp(-sigma * 0.4), atol=REFERENCE_SLAB_ABS)

    def test_axis_parallel_rays_on_a_face_do_not_divide_by_zero(self):
        o = np.array([[0.5, 0.5, -1.0], [2.0, 0.5, -1.0], [1.0, 0.5, -1.0]])
        d = np.array([[0.0, 0.0, 1.0]] * 3)
        t0, t1 = raymarch_reference.ray_box_interval(o, d, np.zeros(3), np.ones(3))
        assert (t0[0], t1[0]) == (1.0, 2.0)
        assert t1[1] <= t0[1]  # misses
        assert np.all(np.isfinite(t0))


def test_default_tf_of_constant_data_shows_it():
    tf = transfer_function.default_for(np.full((2, 2, 2), 3.0), 5.0)
    assert tf.classify(np.array([3.0]))[1][0] == pytest.approx(5.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_first_nonfinite_index_finds_the_first_bad_voxel(bad):
    from volviz.core.volume import first_nonfinite_index

    data = np.full((5, 6, 7), np.finfo(np.float32).max, np.float32)  # finite extremes are fine
    data[0, 0, 0] = -np.finfo(np.float32).max
    assert first_nonfinite_index(data) is None
    data[3, 1, 4], data[4, 5, 6] = bad, bad
    assert first_nonfinite_index(data) == (3, 1, 4)
