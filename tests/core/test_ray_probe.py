"""The probe under the mouse (core/ray_probe.py) against closed forms: a uniform slab is seen
half opaque ln 2 / sigma into it; a faint blob at its largest value; a vector where the volume
carries one; a ray that misses says so."""

import numpy as np

from volviz.core.ray_probe import probe_ray
from volviz.core.transfer_function import TransferFunction
from volviz.core.volume import Volume

AFFINE = np.diag([0.1, 0.1, 0.1, 1.0])  # 21^3 vertices over [0, 2]^3


def _tf(sigma):
    return TransferFunction((0.0, 1.0), ((0.0, (1, 1, 1)), (1.0, (1, 1, 1))), ((0.0, sigma), (1.0, sigma)))


def test_a_uniform_slab_is_seen_half_opaque_ln2_over_sigma_in():
    volume = Volume(np.ones((21, 21, 21), np.float32), AFFINE)
    found = probe_ray(volume, _tf(2.0), origin=[-1.0, 1.0, 1.0], direction=[1.0, 0.0, 0.0])
    assert found.how == "half opaque"
    step = 0.05
    assert abs(found.point[0] - np.log(2) / 2.0) <= step  # the sample where T first falls to 1/2
    np.testing.assert_allclose(found.point[1:], [1.0, 1.0])


def test_a_faint_blob_is_probed_at_its_largest_value_and_a_miss_is_none():
    i = np.arange(21) * 0.1
    x, y, z = np.meshgrid(i, i, i, indexing="ij")
    blob = np.exp(-((x - 1.3) ** 2 + (y - 1.0) ** 2 + (z - 1.0) ** 2) / 0.05).astype(np.float32)
    found = probe_ray(Volume(blob, AFFINE), _tf(1e-3), origin=[1.0, 1.0, 5.0], direction=[0.0, 0.0, -1.0])
    assert found.how == "largest" and abs(found.point[2] - 1.0) <= 0.05
    assert probe_ray(Volume(blob, AFFINE), _tf(1.0), origin=[5.0, 5.0, 5.0], direction=[1.0, 0.0, 0.0]) is None


def test_the_vector_where_the_volume_carries_one():
    v = np.zeros((21, 21, 21, 3), np.float32)
    v[..., 0] = np.arange(21)[:, None, None] * 0.1  # vx = x
    volume = Volume(np.linalg.norm(v, axis=-1), AFFINE, vector=v, vector_name="v")
    found = probe_ray(volume, _tf(50.0), origin=[1.55, 1.0, -1.0], direction=[0.0, 0.0, 1.0])
    np.testing.assert_allclose(found.vector, [1.55, 0.0, 0.0], atol=1e-6)
    assert "v (1.55, 0, 0)" in found.text("v_magnitude")
