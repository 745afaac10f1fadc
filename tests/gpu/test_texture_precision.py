"""Compact textures: half, normalised 16-bit and 8-bit volume textures decode to the
values within their quantisation bound, the preview's images move by no more than that
bound allows, and the budget rule takes 16 bits a voxel before it halves the resolution."""

import math

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_ABS, PROJECTION_ABS, UNORM8_FILTERED_LEVELS, UNORM8_MIN_ERROR
from volviz.core import analytic_fields, camera, transfer_function
from volviz.core.multiresolution import fit_compact
from volviz.core.preview_settings import PreviewSettings
from volviz.core.texture_precision import PRECISIONS, encoding_for
from volviz.core.volume import Volume, affine_from_voxel_size

COMPACT = ("half", "unorm16", "unorm8")


def _blobs():
    volume = analytic_fields.gaussian_blobs((40, 36, 32), size=2.0)
    volume.data[...] = volume.data * 3.0e4 + 250.0  # far from [0, 1]: the encoding must carry it
    return volume


def _camera():
    return camera.Camera.perspective(camera.look_at((2.2, -2.8, 1.6), (0, 0, 0)), 48, 40, math.radians(40))


def _render(addon, volume, tf, settings, precision):
    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create(volume, tf, precision)
    assert resources.precision == precision
    return raymarch.render_offscreen(resources, _camera(), settings)


@pytest.mark.gpu
@pytest.mark.parametrize("precision", COMPACT)
def test_a_mip_moves_by_no_more_than_the_quantisation_bound(addon, gpu_info, precision):
    # A grey TF over the data's range shows u = (v - lo) / (hi - lo): a value error of e (hi - lo)
    # moves a MIP pixel by at most e.
    volume = _blobs()
    lo, hi = float(volume.data.min()), float(volume.data.max())
    grey = transfer_function.TransferFunction((lo, hi), ((0.0, (0, 0, 0)), (1.0, (1, 1, 1))), ((0, 1), (1, 1)))
    settings = PreviewSettings(mode="mip", samples_per_voxel=2.0)
    reference = _render(addon, volume, grey, settings, "float32")
    image = _render(addon, volume, grey, settings, precision)
    error = np.abs(image[..., 0] - reference[..., 0]).max()
    assert reference[..., 0].max() > 0.8
    bound = UNORM8_FILTERED_LEVELS / 255 if precision == "unorm8" else PRECISIONS[precision].value_error
    assert error <= bound + PROJECTION_ABS, error
    if precision == "unorm8":
        assert error > UNORM8_MIN_ERROR, "an 8-bit texture must show its quantisation (else the test sees float32)"


@pytest.mark.gpu
@pytest.mark.parametrize("precision", COMPACT)
def test_compositing_and_the_isosurface_decode_the_values(addon, gpu_info, precision):
    volume = _blobs()
    tf = transfer_function.preset("viridis", (250.0, 250.0 + 3.0e4), 12.0)
    composite = PreviewSettings(samples_per_voxel=2.0)
    reference = _render(addon, volume, tf, composite, "float32")
    error = np.abs(_render(addon, volume, tf, composite, precision) - reference).max()
    assert reference[..., 3].max() > 0.5
    assert error < 8 * PRECISIONS[precision].value_error + PROJECTION_ABS, error  # a few LUT slopes' worth
    # The threshold is taken to the stored values: the surface stays where it was (distance mode).
    dvt = PreviewSettings(mode="dvt", samples_per_voxel=4.0, iso_value=250.0 + 1.5e4)
    distance = _render(addon, volume, tf, dvt, precision)
    reference = _render(addon, volume, tf, dvt, "float32")
    hit = (reference[..., 3] > 0) & (distance[..., 3] > 0)
    assert hit.sum() > 100 and np.array_equal(reference[..., 3] > 0, distance[..., 3] > 0) or precision == "unorm8"
    voxel = min(volume.voxel_size)
    assert np.abs(distance[..., 0] - reference[..., 0])[hit].max() < (0.5 if precision == "unorm8" else 0.05) * voxel


def test_the_encoding_round_trips_within_its_bound():
    data = np.random.default_rng(3).uniform(-7.0e5, 2.0e6, (32, 32, 32)).astype(np.float32)
    for name in COMPACT:
        encoding = encoding_for(data, name)
        stored = encoding.stored(data)
        assert stored.min() >= 0.0 and stored.max() <= 1.0
        offset, scale = encoding.normalisation(-1.0e5, 1.0 / 3.0e6)
        # u computed from stored values equals u computed from the values
        expected = (data.astype(np.float64) + 1.0e5) / 3.0e6
        np.testing.assert_allclose((stored - offset) * scale, expected, atol=FLOAT32_ROUNDING_ABS)  # float32 storage


@pytest.mark.gpu
def test_log_scale_and_label_maps_keep_float32(addon, gpu_info):
    volume = Volume(np.linspace(1e-3, 1e3, 4 * 4 * 4).reshape(4, 4, 4).astype(np.float32), affine_from_voxel_size(1))
    log_tf = transfer_function.preset("inferno", (1e-3, 1e3), 1.0, log_scale=True)
    with pytest.raises(addon.core.errors.VolVizError, match="log-scale transfer function needs float32"):
        addon.gpu_shaders.raymarch.VolumeResources.create(volume, log_tf, "unorm16")
    resources, _level = addon.addon.bridge.preview_render.preview_resources(volume, log_tf, "unorm8")
    assert resources.precision == "float32"


def test_the_budget_rule_takes_16_bits_before_halving():
    volume = Volume(np.zeros((64, 64, 64), np.float32), affine_from_voxel_size(1.0))
    voxels = 64**3
    assert fit_compact(volume, 2048, 4 * voxels)[1:] == (0, "float32")
    assert fit_compact(volume, 2048, 3 * voxels)[1:] == (0, "unorm16")  # 16 bits fit: full resolution
    shown, level, precision = fit_compact(volume, 2048, voxels)  # 1 byte a voxel: halve once, then float32 fits
    assert (level, precision, shown.shape) == (1, "float32", (32, 32, 32))
    assert fit_compact(volume, 2048, 3 * voxels, compact=False)[1:] == (1, "float32")
