"""The GPU ray-march preview on llvmpipe against analytic values and the CPU reference."""

import math

import numpy as np
import pytest

from tolerances import ANALYTIC_SLAB_ABS, PREVIEW_VS_REFERENCE_MAX, PREVIEW_VS_REFERENCE_RMSE
from volviz.core import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.volume import affine_from_voxel_size

pytestmark = pytest.mark.gpu

SLAB_DEPTH = 0.4  # 4 voxels of 0.1 m along z
SIGMA = 2.5
COLOR = (0.9, 0.5, 0.2)


def _render(addon, volume, tf, cam, settings):
    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create(volume, tf)
    return raymarch.render_offscreen(resources, cam, settings)


def test_gpu_reports_its_renderer(gpu_info):
    assert gpu_info.renderer
    assert gpu_info.backend == "OPENGL"


# Steps: several per voxel, about one voxel, and longer than the whole box.
@pytest.mark.parametrize("step", [0.013, 0.1, 0.27, 2.0])
def test_homogeneous_box_seen_straight_on_matches_the_analytic_slab(addon, gpu_info, step):
    volume = analytic_fields.homogeneous_box((10, 10, 4), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), SIGMA, COLOR)
    cam = camera.Camera.orthographic(camera.look_at((0.45, 0.45, 3.0), (0.45, 0.45, 0.0), up=(0, 1, 0)), 32, 32, 0.8)
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=step))
    # The box covers x, y in [-0.05, 0.95]; the view spans [0.05, 0.85]: every pixel sees the slab.
    expected = raymarch_reference.homogeneous_slab_radiance(COLOR, SIGMA, SLAB_DEPTH)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (32, 32, 3)), atol=ANALYTIC_SLAB_ABS)
    np.testing.assert_allclose(image[..., 3], 1 - math.exp(-SIGMA * SLAB_DEPTH), atol=ANALYTIC_SLAB_ABS)


def test_pixels_outside_the_box_stay_empty(addon, gpu_info):
    volume = analytic_fields.homogeneous_box((4, 4, 4), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), SIGMA, COLOR)
    cam = camera.Camera.orthographic(camera.look_at((0.15, 0.15, 3.0), (0.15, 0.15, 0.0), up=(0, 1, 0)), 32, 32, 1.6)
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=0.05))
    # 1.6 m across 32 px = 0.05 m per pixel; the box is 0.4 m wide: 8 px in the middle.
    assert np.count_nonzero(image[..., 3] > 0.5) == 64
    assert image[0, 0].tolist() == [0.0, 0.0, 0.0, 0.0]


CAMERAS = {
    "perspective outside": lambda: camera.Camera.perspective(
        camera.look_at((2.2, -2.9, 1.7), (0.05, 0.0, -0.05)), 48, 40, math.radians(35)
    ),
    "orthographic oblique": lambda: camera.Camera.orthographic(
        camera.look_at((-2.0, 1.0, 2.5), (0.0, 0.0, 0.0)), 40, 48, 2.6
    ),
    "perspective inside the volume": lambda: camera.Camera.perspective(
        camera.look_at((0.2, -0.6, 0.1), (0.0, 0.3, 0.0)), 40, 40, math.radians(70)
    ),
}


@pytest.mark.parametrize("name", list(CAMERAS))
def test_preview_matches_the_cpu_reference_on_a_smooth_field(addon, gpu_info, name):
    volume = analytic_fields.gaussian_blobs((24, 20, 16), size=2.0)
    tf = transfer_function.cool_to_warm((0.0, 1.0), 6.0)
    cam = CAMERAS[name]()
    step = min(volume.voxel_size) / 4.0
    image = _render(addon, volume, tf, cam, PreviewSettings(step_world=step, early_termination=0.0))
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step / 2.0)
    diff = np.abs(image - reference)
    assert reference[..., 3].max() > 0.5, "the test scene must show the volume"
    assert diff.max() < PREVIEW_VS_REFERENCE_MAX
    assert math.sqrt(np.mean(diff**2)) < PREVIEW_VS_REFERENCE_RMSE


def test_every_shader_variant_compiles(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    for settings in (PreviewSettings(), PreviewSettings(early_termination=0.0)):
        assert raymarch.shader_for(settings.defines) is not None


def test_a_missing_egl_library_is_named(addon, monkeypatch):
    gpu_context = addon.gpu_shaders.gpu_context
    monkeypatch.setattr(gpu_context, "EGL_LIBRARIES", ("libEGL.so.1", "libvolviz-absent.so.9"))
    assert gpu_context._missing_libraries() == ["libvolviz-absent.so.9"]
