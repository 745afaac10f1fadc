"""One transfer function gives the same colour and extinction in the preview's
LUT, in the Cycles node tree (evaluated by rendering) and in the Mitsuba grids.

A row of homogeneous blocks, one sampled value each, is seen straight on
through a depth L: every renderer's pixel at a block centre must show what the
core TF says for that value, emission-absorption ``c (1 - exp(-sigma L))`` in
the preview, transmittance ``exp(-sigma L)`` in Mitsuba (absorbing medium);
two depths separate colour from extinction. The Cycles node tree is
evaluated exactly, without Monte Carlo noise or the volume's boundary, by
baking the same node chain onto a surface.
"""

import math

import numpy as np
import pytest

from tolerances import (
    ANALYTIC_SLAB_ABS,
    BAKE_UV_PRECISION,
    FLOAT32_ROUNDING_ABS,
    FLOAT32_ROUNDING_REL,
    FLOAT64_ROUNDING_REL,
    MITSUBA_STDERR_FLOOR,
    MITSUBA_STDERR_SIGMAS,
    NODE_TREE_ABS,
)
from volviz.core import camera, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.transfer_function import FeatureBand
from volviz.core.volume import Volume, affine_from_voxel_size

BLOCK = 4  # voxels per block along x; block centres interpolate within one value
VOXEL = 0.05
VALUES = np.array([0.08, 0.27, 0.45, 0.52, 0.71, 0.93])
DEPTHS = (4, 12)  # voxels along z


def _tfs():
    return {
        "points (ramps)": transfer_function.from_relative(
            (0.0, 1.0), transfer_function.MRI_COLORS, ((0.0, 0.05), (0.5, 0.4), (1.0, 1.0)), 8.0
        ),
        "colour map (LUT image)": transfer_function.preset("viridis", (0.0, 1.0), 8.0),
        "bands (LUT image)": transfer_function.merge_bands(
            [FeatureBand(0.3, 0.3, 0.5, 0.1, 0.6), FeatureBand(0.7, 0.4, -0.3, 0.6, 1.0)], (0.0, 1.0), 8.0
        ),
        "log scale": transfer_function.preset("mri", (1e-3, 1.0), 8.0, log_scale=True),
    }


def _blocks(depth: int) -> Volume:
    data = np.repeat(VALUES, BLOCK)[:, None, None] * np.ones((1, BLOCK, depth))
    return Volume(data.astype(np.float32), affine_from_voxel_size(VOXEL))


def _camera(volume: Volume) -> camera.Camera:
    # Orthographic, straight down -z, one pixel per voxel in x and y.
    nx, ny, nz = volume.shape
    centre = volume.index_to_world_points([((nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2)])[0]
    c2w = camera.look_at(centre + (0, 0, 5.0), centre, up=(0, 1, 0))
    return camera.Camera.orthographic(c2w, nx, ny, nx * VOXEL, clip_start=0.1, clip_end=20.0)


def _block_pixels(image):
    # Block k covers pixel columns BLOCK k .. BLOCK k + 3; average its two middle columns, middle rows.
    cols = np.arange(len(VALUES)) * BLOCK + BLOCK // 2
    return 0.5 * (image[BLOCK // 2, cols - 1] + image[BLOCK // 2, cols])


def _expected_emission(tf, depth):
    color, sigma = tf.classify(VALUES)
    return color * (1.0 - np.exp(-sigma * depth * VOXEL))[:, None]


# The LUT texture itself cannot be read back (a 1D texture's read() is empty in Blender's
# gpu module: a read-back check here compared two empty arrays and always passed); what
# the shader makes of it is checked by rendering, below.


@pytest.mark.gpu
@pytest.mark.parametrize("name", list(_tfs()))
def test_preview_shows_the_tf(addon, gpu_info, name):
    tf = _tfs()[name]
    raymarch = addon.gpu_shaders.raymarch
    for depth in DEPTHS:
        volume = _blocks(depth)
        image = raymarch.render_offscreen(
            raymarch.VolumeResources.create(volume, tf),
            _camera(volume),
            PreviewSettings(samples_per_voxel=4.0, early_termination=0.0),
        )
        np.testing.assert_allclose(_block_pixels(image[..., :3]), _expected_emission(tf, depth), atol=ANALYTIC_SLAB_ABS)


BAKE_WIDTH = 64
MITSUBA_SPP = 1024


def _bake(addon, tf, which: str) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate the material's TF node chain with Cycles by baking it on a plane.

    The plane's u coordinate runs the value linearly over the TF's range, 10 %
    beyond each end (clamping is checked too); Emission = colour or extinction.
    Returns (values at the pixel centres, baked (W, 3) pixels).
    """
    import bpy

    scene = addon.addon.bridge.scene_setup.reset_to_empty_scene()
    bpy.ops.mesh.primitive_plane_add()
    plane = bpy.context.active_object
    material = bpy.data.materials.new("bake")
    plane.data.materials.append(material)
    tree = material.node_tree
    tree.nodes.clear()
    coords = tree.nodes.new("ShaderNodeTexCoord")
    split = tree.nodes.new("ShaderNodeSeparateXYZ")
    to_value = tree.nodes.new("ShaderNodeMapRange")
    vmin, vmax = tf.value_range
    lo, hi = vmin - 0.1 * (vmax - vmin), vmax + 0.1 * (vmax - vmin)
    to_value.inputs["To Min"].default_value, to_value.inputs["To Max"].default_value = lo, hi
    to_value.clamp = False
    tree.links.new(coords.outputs["UV"], split.inputs["Vector"])
    tree.links.new(split.outputs["X"], to_value.inputs["Value"])
    color, sigma = addon.addon.bridge.cycles_material.tf_node_chain(tree, to_value.outputs["Result"], tf, "bake LUT")
    emission = tree.nodes.new("ShaderNodeEmission")
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    if which == "colour":
        tree.links.new(color, emission.inputs["Color"])
    else:
        emission.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        tree.links.new(sigma, emission.inputs["Strength"])
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    image = bpy.data.images.new("baked", BAKE_WIDTH, 2, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    target = tree.nodes.new("ShaderNodeTexImage")
    target.image = image
    tree.nodes.active = target
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.render.bake.margin = 0
    assert bpy.ops.object.bake(type="EMIT") == {"FINISHED"}
    pixels = np.empty(BAKE_WIDTH * 2 * 4, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    values = lo + (hi - lo) * (np.arange(BAKE_WIDTH) + 0.5) / BAKE_WIDTH
    return values, pixels.reshape(2, BAKE_WIDTH, 4)[0, :, :3]


@pytest.mark.cycles
@pytest.mark.parametrize("name", list(_tfs()))
def test_cycles_node_tree_evaluates_to_the_tf(addon, name):
    tf = _tfs()[name]
    values, baked_color = _bake(addon, tf, "colour")
    _, baked_sigma = _bake(addon, tf, "extinction")
    color, sigma = tf.classify(values)
    # The bake evaluates each pixel at a UV known to ~1e-4 of the width: allow
    # the TF's own change over that distance, beyond float rounding.
    dv = BAKE_UV_PRECISION * (values[-1] - values[0])
    (c_hi, s_hi), (c_lo, s_lo) = tf.classify(values + dv), tf.classify(values - dv)
    np.testing.assert_array_less(np.abs(baked_color - color), NODE_TREE_ABS + np.abs(c_hi - c_lo))
    np.testing.assert_array_less(
        np.abs(baked_sigma[:, 0] - sigma), NODE_TREE_ABS * tf.max_extinction + np.abs(s_hi - s_lo)
    )


@pytest.mark.mitsuba
@pytest.mark.parametrize("name", list(_tfs()))
def test_mitsuba_grids_hold_the_tf(addon, name):
    tf = _tfs()[name]
    reference = addon.reference
    black = transfer_function.TransferFunction(
        tf.value_range, ((0.0, (0, 0, 0)), (1.0, (0, 0, 0))), tf.extinction_points, tf.log_scale
    )
    for depth in DEPTHS:
        volume = _blocks(depth)
        sigma_grid, albedo_grid = reference.mitsuba_scene.medium_grids(volume, tf)
        color, sigma = tf.classify(VALUES.astype(np.float32))  # the grid holds float32 values
        np.testing.assert_allclose(sigma_grid[0, 0, ::BLOCK, 0], sigma, rtol=FLOAT32_ROUNDING_REL)
        np.testing.assert_allclose(albedo_grid[0, 0, ::BLOCK], np.clip(color, 0, 1), atol=FLOAT32_ROUNDING_ABS)
        # Absorbing medium (albedo 0) in front of a white environment: exp(-sigma L).
        rendered = reference.mitsuba_render.render_mitsuba(
            reference.mitsuba_scene.ReferenceScene(volume, black, _camera(volume)), spp=MITSUBA_SPP
        )
        # volpath estimates transmittance by delta tracking: each sample is 0 or 1.
        # Compare each block's mean over all its pixels with its binomial standard error.
        expected = np.exp(-sigma * depth * VOXEL)
        # Mitsuba's box filter averages over each pixel's footprint: only the two
        # middle columns of a block see its value alone.
        means = rendered[..., 0].reshape(BLOCK, len(VALUES), BLOCK)[:, :, 1:3].mean(axis=(0, 2))
        samples = BLOCK * 2 * MITSUBA_SPP
        stderr = np.sqrt(expected * (1 - expected) / samples) + MITSUBA_STDERR_FLOOR
        np.testing.assert_array_less(np.abs(means - expected), MITSUBA_STDERR_SIGMAS * stderr)


def test_two_depths_separate_colour_from_extinction():
    # The check above can only pass for the right (c, sigma): I(L1), I(L2) determine both.
    tf = _tfs()["points (ramps)"]
    i1, i2 = (_expected_emission(tf, d) for d in DEPTHS)
    _, sigma = tf.classify(VALUES)
    ratio = (1 - np.exp(-sigma * DEPTHS[1] * VOXEL)) / (1 - np.exp(-sigma * DEPTHS[0] * VOXEL))
    np.testing.assert_allclose(i2[:, 0] / i1[:, 0], ratio, rtol=FLOAT64_ROUNDING_REL)
    assert math.isfinite(ratio.sum())
