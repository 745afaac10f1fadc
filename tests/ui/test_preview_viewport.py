"""The viewport's drawing path, stereo pairs, clip boxes and coarser levels for big volumes."""

import math

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_REL, FLOAT64_ROUNDING_ABS, STEREO_DISPARITY_PX
from volviz.core import analytic_fields, camera, multiresolution, transfer_function
from volviz.core.preview_settings import PreviewSettings, texture_box_planes
from volviz.core.volume import Volume, affine_from_voxel_size

pytestmark = pytest.mark.gpu


@pytest.fixture
def blob_object(addon, scene, tmp_path):
    import bpy

    volume = analytic_fields.gaussian_blobs((24, 20, 16), size=2.0)
    np.save(tmp_path / "blobs.npy", volume.data)
    bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "blobs.npy"),
        use_voxel_size=True,
        voxel_size=volume.voxel_size,
        use_origin=True,
        origin=volume.index_to_world[:3, 3],
    )
    obj = bpy.context.active_object
    obj.location = (0.3, -0.2, 0.1)  # the preview follows the object's transform
    obj.rotation_euler = (0.2, 0.0, 0.4)
    bpy.context.view_layer.update()
    return obj


CAMERA = camera.Camera.perspective(camera.look_at((2.5, -3.2, 1.8), (0.2, -0.1, 0.1)), 40, 36, math.radians(40))


@pytest.mark.parametrize("mode", ["composite", "iso", "mip"])
def test_the_viewport_path_is_the_offscreen_path(addon, gpu_info, blob_object, mode):
    blob_object.volviz.preview_mode = mode
    blob_object.volviz.iso_value = 0.3
    offscreen = addon.addon.bridge.preview_render.render_object_preview(blob_object, CAMERA)
    items = addon.addon.ui.viewport_draw.draw_items([blob_object], interactive=False)
    viewport = addon.gpu_shaders.raymarch.render_items(items, CAMERA)
    assert offscreen[..., 3].max() > 0.2
    np.testing.assert_array_equal(viewport, offscreen)


def test_moving_the_view_draws_the_coarse_step(addon, gpu_info, blob_object):
    items = addon.addon.ui.viewport_draw.draw_items([blob_object], interactive=True)
    volume = items[0][0].volume
    assert items[0][2].step_length(volume) == pytest.approx(min(volume.voxel_size) / 0.5)


def test_the_clip_box_follows_the_object(addon, gpu_info, blob_object):
    blob_object.volviz.use_clip_box = True
    blob_object.volviz.clip_max = (0.5, 1.0, 1.0)
    clipped = addon.addon.bridge.preview_render.render_object_preview(blob_object, CAMERA)
    blob_object.volviz.use_clip_box = False
    full = addon.addon.bridge.preview_render.render_object_preview(blob_object, CAMERA)
    assert 0.2 < clipped[..., 3].sum() / full[..., 3].sum() < 0.8


def test_stereo_pair_shifts_a_voxel_by_its_disparity(addon, gpu_info):
    from volviz.reference.image_metrics import weighted_centroid

    volume = analytic_fields.single_voxel((9, 9, 9), (4, 4, 4), affine_from_voxel_size(0.1, (-0.4, -0.4, -0.4)))
    tf = transfer_function.ramp((0.0, 1.0), 40.0)
    cam = camera.Camera.perspective(camera.look_at((0.0, -2.0, 0.0), (0.0, 0.0, 0.0)), 64, 64, math.radians(30))
    raymarch = addon.gpu_shaders.raymarch
    items = [(raymarch.VolumeResources.create(volume, tf), np.eye(4), PreviewSettings(samples_per_voxel=8))]
    left, right = raymarch.render_stereo(items, cam, interocular=0.2)
    # Parallel cameras 0.2 m apart, 2 m from the voxel: disparity = f * b / z pixels.
    focal_px = 32 / math.tan(math.radians(15))
    disparity = weighted_centroid(left[..., 3])[0] - weighted_centroid(right[..., 3])[0]
    assert disparity == pytest.approx(focal_px * 0.2 / 2.0, abs=STEREO_DISPARITY_PX)


def test_texture_box_planes_keep_the_fraction_of_a_rotated_box():
    affine = np.eye(4)
    c, s = math.cos(0.7), math.sin(0.7)
    affine[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([0.1, 0.2, 0.3])
    affine[:3, 3] = (4.0, -2.0, 1.0)
    volume = Volume(np.zeros((10, 10, 10), np.float32), affine)
    tex_to_world = volume.unit_box_to_world()
    planes = np.array(texture_box_planes(tex_to_world, (0.2, 0.0, 0.5), (0.6, 1.0, 1.0)))
    rng = np.random.default_rng(0)
    q = rng.uniform(0, 1, size=(1000, 3))
    world = q @ tex_to_world[:3, :3].T + tex_to_world[:3, 3]
    kept = np.all(world @ planes[:, :3].T + planes[:, 3] >= 0, axis=1)
    expected = (q[:, 0] >= 0.2) & (q[:, 0] <= 0.6) & (q[:, 2] >= 0.5)
    np.testing.assert_array_equal(kept, expected)


def test_downsampling_keeps_the_volume_in_place_and_its_mean():
    rng = np.random.default_rng(1)
    volume = Volume(rng.uniform(0, 1, (16, 12, 8)).astype(np.float32), affine_from_voxel_size(0.1, (1.0, 2.0, 3.0)))
    coarse = multiresolution.downsample(volume)
    assert coarse.shape == (8, 6, 4)
    np.testing.assert_allclose(coarse.world_corners(), volume.world_corners(), atol=FLOAT64_ROUNDING_ABS)
    assert coarse.data.mean() == pytest.approx(volume.data.mean(), rel=FLOAT32_ROUNDING_REL)
    fitted, level = multiresolution.fit(volume, max_texture_size=5, budget_bytes=1 << 30)
    assert level == 2 and max(fitted.shape) <= 5


@pytest.mark.parametrize("shape", [(37, 6, 5), (2, 3, 1), (1, 1, 1)])
def test_each_coarse_voxel_is_the_mean_of_its_eight_voxels(shape, monkeypatch):
    # The oracle: every coarse voxel against the float64 mean of its 2x2x2 block (edges
    # repeated), across slabs of output planes (a slab of 4 here, so 37 spans ten of them).
    monkeypatch.setattr(multiresolution, "SLAB_PLANES", 4)
    rng = np.random.default_rng(2)
    data = rng.uniform(-1e3, 1e3, shape).astype(np.float32)
    coarse = multiresolution.downsample(Volume(data, np.eye(4))).data
    padded = np.pad(data, [(0, n % 2) for n in shape], mode="edge").astype(np.float64)
    for index in np.ndindex(coarse.shape):
        block = padded[tuple(slice(2 * i, 2 * i + 2) for i in index)]
        assert coarse[index] == np.float32(block.mean())
