"""Property-based tests (hypothesis) of the bpy-free compositing and interpolation kernels:
for any input the generators can make, results stay finite, stay in [0, 1] where they are
physical, and move the way theory says (more extinction never brightens a background seen
through the volume; longer steps never lower a step's opacity)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tolerances import (
    FE_HEX_WEIGHTS_ABS,
    FE_HEX_WEIGHTS_SUM_ABS,
    SPH_KERNEL_MONOTONE_SLACK,
    SPH_PROLONG_MASS_ABS,
    SPH_PROLONG_MASS_REL,
)
from volviz.core import camera, opacity, preintegration, raymarch_reference, sph_deposit, sph_kernels
from volviz.core import transfer_function as tfm
from volviz.core.scan_convert import _weights
from volviz.core.volume import Volume, affine_from_voxel_size

PROPERTY = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
unit = st.floats(0.0, 1.0)
ratio = st.one_of(st.just(0.0), st.floats(1e-12, 1e6))
sigma = st.one_of(st.just(0.0), st.floats(1e-6, 1e6))


@PROPERTY
@given(alpha=unit, r=ratio)
@example(alpha=1.0, r=0.0)  # 0 * log(0): a step of no length through an opaque sample
@example(alpha=0.0, r=1e6)
def test_corrected_opacity_is_an_opacity(alpha, r):
    a = float(opacity.corrected_opacity(alpha, r, 1.0))
    assert 0.0 <= a <= 1.0
    if alpha in (0.0, 1.0) and r > 0:
        assert a == alpha  # exactly, whatever the step


@PROPERTY
@given(alpha=unit, r1=ratio, r2=ratio)
def test_a_longer_step_is_never_more_transparent(alpha, r1, r2):
    short, long = sorted((r1, r2))
    assert opacity.corrected_opacity(alpha, short, 1.0) <= opacity.corrected_opacity(alpha, long, 1.0)


@st.composite
def transfer_functions(draw, log_scale=False):
    n = draw(st.integers(1, 5))
    us = sorted(draw(st.lists(unit, min_size=n, max_size=n)))
    colours = [tuple(draw(st.lists(st.floats(0.0, 4.0), min_size=3, max_size=3))) for _ in us]
    m = draw(st.integers(1, 5))
    ue = sorted(draw(st.lists(unit, min_size=m, max_size=m)))
    sig = [draw(sigma) for _ in ue]
    if log_scale:
        lo = 10.0 ** draw(st.floats(-36, 30))
        value_range = (lo, lo * 10.0 ** draw(st.floats(0.01, 6)))
    else:
        lo = draw(st.floats(-1e6, 1e6))
        value_range = (lo, lo + draw(st.floats(1e-3, 1e6)))
    return tfm.TransferFunction(
        value_range, tuple(zip(us, colours, strict=True)), tuple(zip(ue, sig, strict=True)), log_scale
    )


values = hnp.arrays(np.float64, 16, elements=st.floats(-1e30, 1e30, allow_nan=False, allow_infinity=False))


@PROPERTY
@given(tf=st.one_of(transfer_functions(), transfer_functions(log_scale=True)), v=values)
def test_classification_stays_inside_the_transfer_function(tf, v):
    rgb, sig = tf.classify(v)
    colours = np.array([c for _, c in tf.color_points])
    extinctions = np.array([s for _, s in tf.extinction_points])
    assert np.all(np.isfinite(rgb)) and np.all(np.isfinite(sig))
    assert np.all(rgb >= colours.min(axis=0) - 1e-12) and np.all(rgb <= colours.max(axis=0) + 1e-12)
    assert np.all(sig >= extinctions.min() - 1e-9) and np.all(sig <= extinctions.max() * (1 + 1e-12) + 1e-12)


def _little_scene(data, voxel):
    volume = Volume(np.asarray(data, np.float32), affine_from_voxel_size(voxel))
    centre = volume.index_to_world_points([(np.asarray(data.shape) - 1) / 2])[0]
    c2w = camera.look_at(centre + np.array([0.3, -0.4, 5.0]) * voxel * max(data.shape), centre, up=(0, 1, 0))
    return volume, camera.Camera.perspective(c2w, 6, 5, 0.6)


fields = hnp.arrays(
    np.float64, hnp.array_shapes(min_dims=3, max_dims=3, min_side=1, max_side=5), elements=st.floats(0.0, 1.0)
)


@PROPERTY
@given(tf=transfer_functions(), data=fields, voxel=st.floats(1e-3, 10.0), k=st.floats(1.0, 1e3))
def test_compositing_is_physical_and_more_extinction_never_brightens_the_background(tf, data, voxel, k):
    lo, hi = tf.value_range
    volume, cam = _little_scene(lo + data * (hi - lo), voxel)
    step = voxel / 2
    image = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=step)
    assert np.all(np.isfinite(image))
    assert np.all(image[..., 3] >= 0.0) and np.all(image[..., 3] <= 1.0)
    max_colour = max(max(c) for _, c in tf.color_points)
    assert np.all(image[..., :3] >= 0.0) and np.all(image[..., :3] <= max_colour * image[..., 3:4] + 1e-9)
    denser = tfm.TransferFunction(
        tf.value_range, tf.color_points, tuple((u, s * k) for u, s in tf.extinction_points), tf.log_scale
    )
    dense_image = raymarch_reference.integrate_emission_absorption(volume, denser, cam, max_step=step)
    # The background shows through with weight 1 - alpha: more extinction, no more of it.
    assert np.all(1.0 - dense_image[..., 3] <= 1.0 - image[..., 3] + 1e-12)


@PROPERTY
@given(tf=transfer_functions(), ds=st.floats(1e-6, 1e3))
def test_pre_integrated_segments_are_physical(tf, ds):
    table = preintegration.preintegration_table(tf, ds, size=8, substeps=16)
    assert np.all(np.isfinite(table))
    assert np.all(table[..., 3] >= 0.0) and np.all(table[..., 3] <= 1.0)
    max_colour = max(max(c) for _, c in tf.color_points)
    assert np.all(table[..., :3] >= 0.0) and np.all(table[..., :3] <= max_colour * table[..., 3:4] + 1e-5)
    # Twice the length: never less opaque.
    longer = preintegration.preintegration_table(tf, 2 * ds, size=8, substeps=16)
    assert np.all(longer[..., 3] >= table[..., 3] - 1e-6)


@PROPERTY
@given(name=st.sampled_from(sorted(sph_kernels.KERNELS)), q=hnp.arrays(np.float64, 32, elements=st.floats(0, 10)))
def test_sph_kernels_are_non_negative_and_fall_with_distance(name, q):
    w = sph_kernels.kernel(name).of_q(np.sort(q))
    assert np.all(np.isfinite(w)) and np.all(w >= 0.0)
    assert np.all(np.diff(w) <= SPH_KERNEL_MONOTONE_SLACK)
    assert np.all(w[np.sort(q) >= sph_kernels.SUPPORT] == 0.0)


@PROPERTY
@given(
    coarse=hnp.arrays(
        np.float64, hnp.array_shapes(min_dims=3, max_dims=3, min_side=1, max_side=4), elements=st.floats(0.0, 1e6)
    ),
    ratio_log2=st.integers(1, 3),
)
def test_prolongation_keeps_mass_and_sign(coarse, ratio_log2):
    r = 2**ratio_log2
    fine_shape = tuple(n * r for n in coarse.shape)
    fine = sph_deposit.prolong(coarse, fine_shape, r)
    assert np.all(np.isfinite(fine)) and np.all(fine >= 0.0)
    # Each coarse cell is r^3 fine cells: the same mass at the fine cell volume.
    np.testing.assert_allclose(fine.sum(), coarse.sum() * r**3, rtol=SPH_PROLONG_MASS_REL, atol=SPH_PROLONG_MASS_ABS)


@PROPERTY
@given(
    corners=hnp.arrays(np.float64, (8, 3), elements=st.floats(-0.2, 0.2)),
    local=hnp.arrays(np.float64, (16, 3), elements=st.floats(0.0, 1.0)),
)
def test_hexahedron_weights_are_a_partition_of_unity_inside(corners, local):
    # A unit cube's corners in VTK order, each moved by up to 0.2: points mapped from
    # inside the reference cube get non-negative weights summing to 1.
    cube = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    hexa = cube + corners
    s, t, u = local.T
    shape = np.stack(
        [
            (1 - s) * (1 - t) * (1 - u),
            s * (1 - t) * (1 - u),
            s * t * (1 - u),
            (1 - s) * t * (1 - u),
            (1 - s) * (1 - t) * u,
            s * (1 - t) * u,
            s * t * u,
            (1 - s) * t * u,
        ],
        axis=1,
    )
    points = shape @ hexa
    w, inside = _weights("hexahedron", hexa[None], points[None])
    w = w[0]
    assert np.all(inside) and np.all(np.isfinite(w))
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=FE_HEX_WEIGHTS_SUM_ABS)
    assert np.all(w >= -FE_HEX_WEIGHTS_ABS)
    np.testing.assert_allclose(w @ hexa, points, atol=FE_HEX_WEIGHTS_ABS)  # and they reproduce the point
