"""The Dr.Jit emission-absorption reference integrator (registered with Mitsuba),
and the preview's composite mode against it at the default quality."""

import math

import numpy as np
import pytest

from tolerances import (
    BAND_PREVIEW_ABS,
    BAND_REFERENCES_ABS,
    DRJIT_REFERENCE_SLAB_ABS,
    EA_REFERENCES_ABS,
    MITSUBA_PIXEL_AREA_MEAN_REL,
    PREINTEGRATION_GAIN_RATIO,
    PREVIEW_VS_REFERENCE_MAX,
)
from volviz.core import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.volume import affine_from_voxel_size

pytestmark = pytest.mark.mitsuba

CAMERA = camera.Camera.perspective(camera.look_at((2.2, -2.9, 1.7), (0.05, 0.0, -0.05)), 40, 32, math.radians(35))


def _tfs():
    return {
        "cool to warm": transfer_function.cool_to_warm((0.0, 1.0), 8.0),
        "log scale": transfer_function.preset("mri", (1e-3, 1.0), 10.0, log_scale=True),
        "bands": transfer_function.merge_bands(
            [transfer_function.FeatureBand(0.4, 0.3, 0.5, 0.1, 0.8)], (0.0, 1.0), 10.0
        ),
    }


def test_the_reference_integrator_solves_the_homogeneous_slab(addon):
    volume = analytic_fields.homogeneous_box((10, 10, 4), affine_from_voxel_size(0.1), 1.0)
    tf = transfer_function.constant((0.0, 2.0), 2.5, (0.9, 0.5, 0.2))
    cam = camera.Camera.orthographic(camera.look_at((0.45, 0.45, 3.0), (0.45, 0.45, 0.0), up=(0, 1, 0)), 8, 8, 0.6)
    image = addon.reference.emission_absorption.render_reference(volume, tf, cam)
    expected = raymarch_reference.homogeneous_slab_radiance((0.9, 0.5, 0.2), 2.5, 0.4)
    np.testing.assert_allclose(image[..., :3], np.broadcast_to(expected, (8, 8, 3)), atol=DRJIT_REFERENCE_SLAB_ABS)
    np.testing.assert_allclose(image[..., 3], 1 - math.exp(-2.5 * 0.4), atol=DRJIT_REFERENCE_SLAB_ABS)


# Pieces per voxel of the references, and the bound on their difference: smooth
# TFs converge at second order; a band TF's steep edges at first order only.
REFERENCE_PIECES = {"cool to warm": 32, "log scale": 32, "bands": 128}


@pytest.mark.parametrize("name", list(_tfs()))
def test_two_independent_references_agree(addon, name):
    volume = analytic_fields.gaussian_blobs((20, 20, 20), size=2.0)
    tf = _tfs()[name]
    step = min(volume.voxel_size) / REFERENCE_PIECES[name]
    drjit = addon.reference.emission_absorption.render_reference(volume, tf, CAMERA, step=step)
    numpy = raymarch_reference.integrate_emission_absorption(volume, tf, CAMERA, max_step=step)
    assert numpy[..., 3].max() > 0.3
    bound = BAND_REFERENCES_ABS if name == "bands" else EA_REFERENCES_ABS
    assert np.abs(drjit - numpy).max() < bound


@pytest.mark.gpu
@pytest.mark.parametrize("name", list(_tfs()))
def test_the_preview_at_default_quality_agrees_with_the_reference(addon, gpu_info, name):
    volume = analytic_fields.gaussian_blobs((32, 32, 32), size=2.0)
    tf = _tfs()[name]
    raymarch = addon.gpu_shaders.raymarch
    # The default quality; a band TF's steep edges need pre-integration at 2 samples per voxel.
    settings = PreviewSettings(pre_integration=name == "bands")
    preview = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, tf), CAMERA, settings)
    step = min(volume.voxel_size) / REFERENCE_PIECES[name]
    reference = addon.reference.emission_absorption.render_reference(volume, tf, CAMERA, step=step)
    error = np.abs(preview - reference).max()
    if name != "bands":
        assert error < PREVIEW_VS_REFERENCE_MAX
        return
    plain = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, tf), CAMERA, PreviewSettings())
    assert error < BAND_PREVIEW_ABS
    assert error < PREINTEGRATION_GAIN_RATIO * np.abs(plain - reference).max()  # pre-integration at least ~halves it


def test_the_integrator_renders_through_mitsuba(addon):
    mi = addon.reference.mitsuba_render.mitsuba_module()
    ea = addon.reference.emission_absorption
    ea.register()
    volume = analytic_fields.gaussian_blobs((16, 16, 16), size=2.0)
    tf = _tfs()["cool to warm"]
    integrator = mi.load_dict({"type": ea.PLUGIN, "step": 0.01})
    integrator.configure(volume, tf)
    scene = mi.load_dict({"type": "scene", "sensor": addon.reference.mitsuba_scene.sensor_dict(CAMERA, 16, 0)})
    image = np.array(mi.render(scene, integrator=integrator, spp=16))
    centres = ea.render_reference(volume, tf, CAMERA)
    assert np.all(np.isfinite(image))
    # Mitsuba averages over each pixel's area, the reference samples its centre.
    assert abs(image[..., :3].mean() - centres[..., :3].mean()) < MITSUBA_PIXEL_AREA_MEAN_REL * centres[..., :3].mean()
