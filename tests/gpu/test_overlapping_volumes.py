"""Overlapping volumes blended sample by sample: two fields whose boxes overlap, each
with its own TF and placement, are drawn in one pass as one medium (extinctions added,
emission weighted by them), equal to the CPU reference of the summed media; volumes apart,
or with an effect of their own, are drawn as before."""

import dataclasses
import math

import numpy as np
import pytest

from tolerances import OVERLAP_VS_REFERENCE_MAX, OVERLAP_VS_REFERENCE_RMSE
from volviz.core import analytic_fields, camera, raymarch_reference, transfer_function
from volviz.core.preview_settings import PreviewSettings

pytestmark = pytest.mark.gpu

RED = transfer_function.ramp((0.0, 1.0), 12.0, color=(1.0, 0.2, 0.1))
BLUE = transfer_function.ramp((0.0, 0.8), 20.0, color=(0.1, 0.4, 1.0))
SETTINGS = PreviewSettings(samples_per_voxel=4.0, early_termination=0.0, empty_skip=False)


def _rotation(angle: float, shift) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = shift
    return m


def _pair():
    """A CT-like field on one grid and a PET-like one on another (coarser, rotated, shifted),
    overlapping over part of both."""
    ct = analytic_fields.gaussian_blobs((36, 32, 28), size=1.6)
    pet = analytic_fields.gaussian_blobs((20, 22, 18), size=1.2, blobs=(((0.1, 0.0, 0.05), 0.25, 0.9),))
    return [(ct, RED, np.eye(4)), (pet, BLUE, _rotation(0.5, (0.35, 0.2, 0.1)))]


CAMERA = camera.Camera.perspective(camera.look_at((2.6, -3.0, 1.7), (0.15, 0.05, 0.0)), 48, 40, math.radians(38))


def _items(addon, members, settings=SETTINGS):
    raymarch = addon.gpu_shaders.raymarch
    return [(raymarch.VolumeResources.create(v, tf), m, settings) for v, tf, m in members]


def test_overlapping_volumes_are_one_medium(addon, gpu_info):
    members = _pair()
    raymarch = addon.gpu_shaders.raymarch
    items = _items(addon, members)
    assert [len(g) for g in addon.gpu_shaders.overlap.groups(items)] == [2]
    image = raymarch.render_items(items, CAMERA)
    step = min(min(v.voxel_size) for v, _, _ in members) / 8.0
    reference = raymarch_reference.integrate_overlapping(members, CAMERA, step)
    assert reference[..., 3].max() > 0.5  # both in view, overlapping
    difference = (image - reference)[~_silhouettes(members, CAMERA)]
    assert np.abs(difference).max() <= OVERLAP_VS_REFERENCE_MAX
    assert np.sqrt(np.mean(difference**2)) <= OVERLAP_VS_REFERENCE_RMSE
    # One after another (each volume whole over the next) is another picture in the overlap.
    nearer, farther = (
        raymarch_reference.integrate_emission_absorption(v, tf, _placed(CAMERA, m), step) for v, tf, m in members
    )
    one_after_another = np.maximum(
        np.abs(nearer + (1 - nearer[..., 3:]) * farther - reference).max(),
        np.abs(farther + (1 - farther[..., 3:]) * nearer - reference).max(),
    )
    assert one_after_another > 50 * OVERLAP_VS_REFERENCE_MAX


def _silhouettes(members, cam) -> np.ndarray:
    """(height, width) bool: pixels within one pixel of a box's outline, where a ray grazes
    an edge or a corner and a path 1e-7 of the box longer moves the pixel by 4e-3 (in one
    volume's own pass as here); compared everywhere else."""
    from scipy import ndimage

    origins, dirs = cam.pixel_centre_rays()
    outline = np.zeros((cam.height, cam.width), bool)
    for volume, _tf, object_to_world, *clip in members:
        to_index = np.linalg.inv(np.asarray(object_to_world) @ volume.index_to_world)
        o = origins.reshape(-1, 3) @ to_index[:3, :3].T + to_index[:3, 3]
        d = dirs.reshape(-1, 3) @ to_index[:3, :3].T
        enter, leave = raymarch_reference.ray_box_interval(o, d, np.full(3, -0.5), np.asarray(volume.shape) - 0.5)
        enter, leave = raymarch_reference.clip_interval(  # a cut's edges too
            origins.reshape(-1, 3), dirs.reshape(-1, 3), enter, leave, clip[0] if clip else ()
        )
        hit = (leave > enter).reshape(cam.height, cam.width)
        outline |= ndimage.binary_dilation(hit) & ~ndimage.binary_erosion(hit)
    return outline


def _placed(cam, object_to_world):
    """The camera in a volume's object space (the reference takes the volume unmoved)."""
    return camera.Camera(np.linalg.inv(object_to_world) @ cam.camera_to_world, cam.projection, cam.width, cam.height)


def test_volumes_apart_or_with_effects_of_their_own_are_drawn_alone(addon, gpu_info):
    overlap = addon.gpu_shaders.overlap
    members = _pair()
    apart = [members[0], (members[1][0], members[1][1], _rotation(0.5, (5.0, 0.0, 0.0)))]
    assert [len(g) for g in overlap.groups(_items(addon, apart))] == [1, 1]
    shaded = PreviewSettings(pre_integration=True)
    items = _items(addon, members)
    items[1] = (items[1][0], items[1][1], shaded)
    assert [len(g) for g in overlap.groups(items)] == [1, 1]
    # Drawn alone, a volume's image is its own pass's: the same as without the other.
    single = _items(addon, members[:1])
    raymarch = addon.gpu_shaders.raymarch
    alone = raymarch.render_items(single, CAMERA)
    far = _items(addon, apart)
    with_far = raymarch.render_items(far, CAMERA)
    np.testing.assert_array_equal(with_far[..., 3] > 0, (alone[..., 3] > 0) | (with_far[..., 3] > 0))


def test_overlapping_volumes_each_cut_by_its_own_clip_planes_are_one_medium(addon, gpu_info):
    # CT cut to its upper half (z >= 0), PET by a slanted plane: drawn in one pass, each
    # volume's part of a ray ends at its own cut, equal to the reference of the summed media
    # cut so; the CT's cut shows (the image differs from the uncut pair's).
    raymarch = addon.gpu_shaders.raymarch
    members = _pair()
    planes = (((0.0, 0.0, 1.0, 0.0),), ((-0.6, 0.8, 0.0, 0.1), (0.0, 0.0, -1.0, 0.3)))
    cut = [(*member, clip) for member, clip in zip(members, planes, strict=True)]
    items = [
        (raymarch.VolumeResources.create(v, tf), m, dataclasses.replace(SETTINGS, clip_planes=clip))
        for v, tf, m, clip in cut
    ]
    assert [len(g) for g in addon.gpu_shaders.overlap.groups(items)] == [2]
    image = raymarch.render_items(items, CAMERA)
    step = min(min(v.voxel_size) for v, _, _ in members) / 8.0
    reference = raymarch_reference.integrate_overlapping(cut, CAMERA, step)
    uncut = raymarch_reference.integrate_overlapping(members, CAMERA, step)
    compared = ~_silhouettes(cut, CAMERA) & ~_silhouettes(members, CAMERA)
    difference = (image - reference)[compared]
    assert np.abs(difference).max() <= OVERLAP_VS_REFERENCE_MAX
    assert np.sqrt(np.mean(difference**2)) <= OVERLAP_VS_REFERENCE_RMSE
    assert np.abs(uncut - reference)[compared].max() > 50 * OVERLAP_VS_REFERENCE_MAX


def test_an_overlapping_field_with_holes_is_blended_within_its_mask(addon, gpu_info):
    # The CT-like field (0.5 to 1) with a slot cut out of it (an FE mesh's hole: 0 there,
    # outside its inside mask) overlapping the PET-like one, seen straight down the slot's
    # faces: drawn in one pass, the slotted field is interpolated among its inside voxels and
    # adds no medium in the slot, equal to the reference of the summed media sampled so;
    # plain interpolation ramps the field towards the slot's 0 within a voxel of its faces.
    from volviz.core.volume import Volume

    raymarch = addon.gpu_shaders.raymarch
    (ct, _red, ct_place), pet = _pair()
    active = np.ones(ct.shape, bool)
    active[14:22] = False  # a slot through the middle along x: faces at i = 13.5 and 21.5
    values = np.where(active, 0.5 + 0.5 * ct.data / ct.data.max(), 0.0).astype(np.float32)
    slotted = Volume(values, ct.index_to_world, "ct", active=active, zeros_inside=True)
    light = transfer_function.ramp((0.0, 1.0), 3.0, color=(1.0, 0.2, 0.1))
    members = [(slotted, light, ct_place), pet]
    items = _items(addon, members)
    assert items[0][0].inside_tex is not None
    assert [len(g) for g in addon.gpu_shaders.overlap.groups(items)] == [2]
    corners = slotted.world_corners()
    centre = corners.mean(axis=0)
    width = float(np.ptp(corners[:, 0]))
    down = camera.Camera.orthographic(
        camera.look_at(centre + (0.0, 0.0, 4.0), centre, up=(0, 1, 0)), 96, 64, width, clip_start=1.0, clip_end=10.0
    )
    image = raymarch.render_items(items, down)
    step = min(min(v.voxel_size) for v, _, _ in members) / 8.0
    reference = raymarch_reference.integrate_overlapping(members, down, step)
    plain = raymarch_reference.integrate_overlapping(
        [(Volume(slotted.data, slotted.index_to_world, "ct"), light, ct_place), pet], down, step
    )
    origins, _ = down.pixel_centre_rays()
    i = (
        origins[..., :3] @ np.linalg.inv(slotted.index_to_world)[:3, :3].T
        + np.linalg.inv(slotted.index_to_world)[:3, 3]
    )[..., 0]
    at_a_face = (np.abs(i - 13.5) < 0.05) | (np.abs(i - 21.5) < 0.05)  # where the mask's 1/2 flips the ray
    compared = ~_silhouettes(members, down) & ~at_a_face
    difference = (image - reference)[compared]
    assert np.abs(difference).max() <= OVERLAP_VS_REFERENCE_MAX
    assert np.sqrt(np.mean(difference**2)) <= OVERLAP_VS_REFERENCE_RMSE
    assert np.abs(plain - reference)[compared].max() > 50 * OVERLAP_VS_REFERENCE_MAX
