"""Holes and mesh boundaries: a field defined on part of its box (resampled from an FE
mesh with a hole: its ``active`` mask) is interpolated among the inside voxels only, so the
preview shows no ramp towards the hole's 0 at its edge; the mask travels in the VDB beside
the field (and is no field of its own)."""

import numpy as np
import pytest

from tolerances import (
    ANALYTIC_SLAB_ABS,
    HOLE_BAND_MIN_RATIO,
    HOLE_SLOT_MAX_RATIO,
    HOLE_UNMASKED_BAND_MAX_RATIO,
    HOLE_UNMASKED_RAMP,
    PROJECTION_ABS,
)
from volviz.core import camera, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.raymarch_reference import homogeneous_slab_radiance
from volviz.core.volume import Volume, affine_from_voxel_size

VOXEL = 0.1
VALUE = 0.6
HOLE = (6, 10)  # voxels 6 <= i < 10 are the hole through the mesh (outside it)
TF = transfer_function.ramp((0.0, 1.0), 10.0, color=(0.9, 0.7, 0.3))
# For the projections: the colour is the value (a grey ramp), so a ramped value shows.
GREY = transfer_function.TransferFunction((0.0, 1.0), ((0.0, (0, 0, 0)), (1.0, (1, 1, 1))), ((0.0, 1.0), (1.0, 1.0)))


def _slab_with_a_hole() -> Volume:
    """A constant field on 16 x 12 x 10 voxels with a slot through it, 0 there (as resampling
    writes it outside the mesh)."""
    shape = (16, 12, 10)
    active = np.ones(shape, bool)
    active[HOLE[0] : HOLE[1]] = False
    data = np.where(active, VALUE, 0.0).astype(np.float32)
    return Volume(data, affine_from_voxel_size(VOXEL), field_name="stress", active=active, zeros_inside=True)


def _down_z(volume, width_px):
    """Orthographic rays straight down -z over the volume's x extent, one pixel row."""
    nx, ny, nz = volume.shape
    centre = volume.index_to_world_points([((nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2)])[0]
    c2w = camera.look_at(centre + (0, 0, 5.0), centre, up=(0, 1, 0))
    return camera.Camera.orthographic(c2w, width_px, 4, nx * VOXEL, clip_start=1.0, clip_end=30.0)


def _plain(volume) -> Volume:
    """The same voxels without their inside mask: the plain path, for contrast."""
    return Volume(volume.data, volume.index_to_world, field_name="stress")


def _columns(x_index) -> tuple[np.ndarray, np.ndarray]:
    """(inside, slot): the pixel columns through the mesh (inside the box, off the slot's faces
    at 5.5 and 9.5 by 0.05 voxel) and those inside the slot."""
    faces = (HOLE[0] - 0.5, HOLE[1] - 0.5)
    inside = ((x_index < faces[0] - 0.05) | (x_index > faces[1] + 0.05)) & (np.abs(x_index - 7.5) < 7.95)
    slot = (x_index > faces[0] + 0.05) & (x_index < faces[1] - 0.05)
    return inside, slot


@pytest.mark.gpu
@pytest.mark.parametrize("with_mask", [True, False])
def test_the_edge_of_a_hole_keeps_the_inside_value(addon, gpu_info, with_mask):
    raymarch = addon.gpu_shaders.raymarch
    volume = _slab_with_a_hole()
    if not with_mask:
        volume = _plain(volume)
    cam = _down_z(volume, 160)  # 10 pixels a voxel across x
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, TF), cam, PreviewSettings())
    origins, _ = cam.pixel_centre_rays()
    x_index = origins[1, :, 0] / VOXEL  # each pixel column's index position along x
    row = image[1]
    # Up to the faces between the hole's voxels and the mesh's (at 5.5 and 9.5), inside the box.
    inside, slot = _columns(x_index)
    depth = volume.shape[2] * VOXEL
    expected = homogeneous_slab_radiance(
        TF.color_at(np.array([VALUE]))[0], float(TF.extinction_at(np.array([VALUE]))[0]), depth
    )
    error = np.abs(row[inside, :3] - expected).max()
    if with_mask:
        assert error <= ANALYTIC_SLAB_ABS  # the full value up to the hole's face
        assert row[slot, 3].max() == 0.0  # nothing in the hole
    else:
        assert error > 10 * ANALYTIC_SLAB_ABS  # the ramp the mask removes (interpolation towards the hole's 0)


@pytest.mark.gpu
@pytest.mark.parametrize("mode", ["mip", "minip", "average"])
def test_projections_of_a_field_with_a_hole_take_its_inside_samples(addon, gpu_info, mode):
    # MIP, MinIP and average over the slotted constant field: every ray through the mesh
    # projects exactly its value up to the slot's faces (plain interpolation ramps towards
    # the slot's 0 within a voxel of them, and MinIP would see that 0 on every ray that
    # passes near the slot).
    raymarch = addon.gpu_shaders.raymarch
    volume = _slab_with_a_hole()
    cam = _down_z(volume, 160)
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, GREY), cam, PreviewSettings(mode=mode))
    plain_volume = _plain(volume)
    plain = raymarch.render_offscreen(
        raymarch.VolumeResources.create(plain_volume, GREY), cam, PreviewSettings(mode=mode)
    )
    origins, _ = cam.pixel_centre_rays()
    x_index = origins[1, :, 0] / VOXEL
    inside, _slot = _columns(x_index)
    expected = GREY.color_at(np.array([VALUE]))[0]
    assert np.abs(image[1, inside, :3] - expected).max() <= PROJECTION_ABS
    assert np.abs(plain[1, inside, :3] - expected).max() > HOLE_UNMASKED_RAMP  # the ramp, without the mask


def test_the_inside_mask_travels_in_the_vdb_beside_its_field(addon, tmp_path):
    vdb_read = addon.addon.bridge.vdb_read
    vdb_write = addon.addon.bridge.vdb_write
    volume = _slab_with_a_hole()
    path = vdb_write.write_vdb(tmp_path / "fe.vdb", [volume])
    read = vdb_read.read_vdb(path)
    assert [v.field_name for v in read] == ["stress"]  # the mask is no field of its own
    assert read[0].has_holes
    np.testing.assert_array_equal(read[0].active, volume.active)
    np.testing.assert_array_equal(read[0].data, volume.data)
    whole = Volume(np.full((4, 4, 4), 0.5, np.float32), np.eye(4), active=np.ones((4, 4, 4), bool), zeros_inside=True)
    path = vdb_write.write_vdb(tmp_path / "whole.vdb", [whole])
    assert not vdb_read.read_vdb(path)[0].has_holes  # no mask written for a field defined everywhere


@pytest.mark.cycles
@pytest.mark.parametrize("with_mask", [True, False])
def test_cycles_keeps_the_inside_value_at_the_hole_too(addon, scene, gpu_info, tmp_path, with_mask):
    # The material divides the field by its interpolated inside mask and keeps what reaches
    # 1/2, as the preview does: in Cycles (emission style, a black world) the band within a
    # voxel of the slot's faces is as bright as the mesh's middle; without the mask it ramps.
    import bpy

    from volviz.core.effects import Effects

    volume = _slab_with_a_hole()
    if not with_mask:
        volume = _plain(volume)
    path = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "slot.vdb", [volume])
    assert bpy.ops.volviz.import_grid(filepath=str(path), frame_camera=False) == {"FINISHED"}
    obj = bpy.context.active_object
    settings = obj.volviz
    settings.style = "emission"
    settings.value_min, settings.value_max, settings.max_extinction = 0.0, 1.0, 10.0
    cam = _down_z(volume, 160)
    cam = camera.Camera.orthographic(
        cam.camera_to_world, 160, 16, volume.shape[0] * VOXEL, clip_start=1.0, clip_end=30.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.0, 0.0, 0.0), 1.0)
    scene.render.resolution_x, scene.render.resolution_y = cam.width, cam.height
    scene.render.resolution_percentage = 100
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=True, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=32),
    )
    image = addon.addon.bridge.cycles_render.render_cycles(scene)
    origins, _ = cam.pixel_centre_rays()
    x_index = origins[cam.height // 2, :, 0] / VOXEL
    column = image[4:-4, :, :3].mean(axis=(0, 2))
    middle = column[(x_index > 1) & (x_index < 4)].mean()
    band = column[((x_index > 5.0) & (x_index < 5.4)) | ((x_index > 9.6) & (x_index < 10.0))].mean()
    if with_mask:
        assert band >= HOLE_BAND_MIN_RATIO * middle
        assert column[(x_index > 6) & (x_index < 9)].max() <= HOLE_SLOT_MAX_RATIO * middle  # nothing in the slot
    else:
        assert band < HOLE_UNMASKED_BAND_MAX_RATIO * middle


def _rising_with_a_hole() -> Volume:
    """The slotted box of ``_slab_with_a_hole`` holding y / (ny - 1) (0 to 1 along y) inside
    the mesh: its 0.5 isosurface is the plane j = 5.5, cut by the slot; the slot's faces
    close the solid above the level."""
    volume = _slab_with_a_hole()
    j = np.arange(volume.shape[1], dtype=np.float32) / (volume.shape[1] - 1)
    data = np.where(volume.active, j[None, :, None], 0.0).astype(np.float32)
    return Volume(data, volume.index_to_world, field_name="stress", active=volume.active, zeros_inside=True)


def _looking(volume, direction, up, size_px, extent):
    """Orthographic rays along ``direction`` through the box's centre, ``size_px`` (width,
    height) pixels over ``extent`` world units across."""
    nx, ny, nz = volume.shape
    centre = volume.index_to_world_points([((nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2)])[0]
    c2w = camera.look_at(centre - 5.0 * np.asarray(direction, float), centre, up=up)
    return camera.Camera.orthographic(c2w, *size_px, extent, clip_start=1.0, clip_end=30.0)


ISO_HOLES_ABS = 1e-4  # a linear field among inside voxels is linear: the refined hit is exact


@pytest.mark.gpu
@pytest.mark.parametrize("with_mask", [True, False])
def test_an_isosurface_of_a_field_with_a_hole_stays_where_the_field_says_up_to_the_hole(addon, gpu_info, with_mask):
    # Rays up +y onto the 0.5 surface of y / (ny - 1): every ray through the mesh meets it
    # at j = 5.5, 0.6 above the box's bottom (DVT: the distance), up to the slot's faces; and
    # its normal is -y there (shaded iso's normals). Plain interpolation ramps the field
    # towards the slot's 0 within a voxel of its faces: the surface rises and tilts there.
    raymarch = addon.gpu_shaders.raymarch
    volume = _rising_with_a_hole()
    if not with_mask:
        volume = _plain(volume)
    cam = _looking(volume, (0, 1, 0), (0, 0, 1), (160, 4), volume.shape[0] * VOXEL)
    resources = raymarch.VolumeResources.create(volume, GREY)
    distance = raymarch.render_offscreen(resources, cam, PreviewSettings(mode="dvt", iso_value=0.5))
    normals = raymarch.render_offscreen(resources, cam, PreviewSettings(mode="iso", iso_value=0.5, output_normals=True))
    origins, _ = cam.pixel_centre_rays()
    x_index = origins[1, :, 0] / VOXEL
    inside, slot = _columns(x_index)
    depth_error = np.abs(distance[1, inside, 0] - 6 * VOXEL).max()
    normal_error = np.abs(normals[1, inside, :3] - (0.0, -1.0, 0.0)).max()
    if with_mask:
        assert depth_error <= ISO_HOLES_ABS and normal_error <= ISO_HOLES_ABS
        assert distance[1, slot, 3].max() == 0.0  # no surface in the slot
    else:
        assert depth_error > 0.1 and normal_error > 0.1


@pytest.mark.gpu
@pytest.mark.parametrize("with_mask", [True, False])
def test_a_holes_face_closes_an_isosurface_where_the_field_is_above_its_level(addon, gpu_info, with_mask):
    # Cut at the slot's middle (a clip plane keeping x >= 7.5 voxels) and looked at along +x,
    # rays start in the slot and meet the mesh at its face, x = 9.5 voxels: where the field
    # there is above 0.5 (j > 5.5) that face is the surface, 2 voxels from the cut, facing
    # -x; below it there is no surface at all. Plain interpolation puts the surface where
    # the ramp into the mesh reaches 0.5, deeper the lower the field.
    raymarch = addon.gpu_shaders.raymarch
    volume = _rising_with_a_hole()
    if not with_mask:
        volume = _plain(volume)
    cam = _looking(volume, (1, 0, 0), (0, 1, 0), (10, 120), 0.1)  # 120 rows over y's 1.2
    cut = ((1.0, 0.0, 0.0, -7.5 * VOXEL),)
    resources = raymarch.VolumeResources.create(volume, GREY)
    distance = raymarch.render_offscreen(
        resources, cam, PreviewSettings(mode="dvt", iso_value=0.5, clip_planes=cut, empty_skip=False)
    )
    normals = raymarch.render_offscreen(
        resources, cam, PreviewSettings(mode="iso", iso_value=0.5, clip_planes=cut, output_normals=True)
    )
    origins, _ = cam.pixel_centre_rays()
    y_index = origins[:, 5, 1] / VOXEL
    above = (y_index > 5.5 + 0.3) & (y_index < 11.5 - 0.05)
    below = (y_index < 5.5 - 0.05) & (y_index > -0.45)
    depth_error = np.abs(distance[above, 5, 0] - 2 * VOXEL).max()
    if with_mask:
        assert depth_error <= ISO_HOLES_ABS
        assert np.abs(normals[above, 5, :3] - (-1.0, 0.0, 0.0)).max() <= ISO_HOLES_ABS
        assert distance[below, 5, 3].max() == 0.0
    else:
        assert depth_error > 0.02


@pytest.mark.gpu
def test_several_isosurfaces_of_a_field_with_a_hole_are_closed_by_its_faces(addon, gpu_info):
    # Two half-opaque flat surfaces of the rising field, 0.3 red and 0.7 green. From below
    # (+y) every ray through the mesh crosses both: 0.5 red + 0.25 green, alpha 0.75, up to
    # the slot's faces (plain interpolation loses the 0.7 crossing within a voxel of them),
    # nothing in the slot. From the cut slot along +x, a ray meets the face: where the field
    # there is between the levels only the red surface's face, above both both, below none.
    raymarch = addon.gpu_shaders.raymarch
    volume = _rising_with_a_hole()
    surfaces = ((0.3, (1.0, 0.0, 0.0), 0.5), (0.7, (0.0, 1.0, 0.0), 0.5))
    settings = PreviewSettings(mode="iso", isosurfaces=surfaces, shading=False)
    both = np.array([0.5, 0.25, 0.0, 0.75])
    from_below = _looking(volume, (0, 1, 0), (0, 0, 1), (160, 4), volume.shape[0] * VOXEL)
    plain_volume = _plain(volume)
    images = [
        raymarch.render_offscreen(raymarch.VolumeResources.create(v, GREY), from_below, settings)
        for v in (volume, plain_volume)
    ]
    origins, _ = from_below.pixel_centre_rays()
    x_index = origins[1, :, 0] / VOXEL
    inside, slot = _columns(x_index)
    assert np.abs(images[0][1, inside] - both).max() <= PROJECTION_ABS
    assert images[0][1, slot, 3].max() == 0.0
    assert np.abs(images[1][1, inside] - both).max() > 0.1

    from_slot = _looking(volume, (1, 0, 0), (0, 1, 0), (10, 120), 0.1)
    cut = PreviewSettings(mode="iso", isosurfaces=surfaces, shading=False, clip_planes=((1.0, 0.0, 0.0, -7.5 * VOXEL),))
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, GREY), from_slot, cut)
    origins, _ = from_slot.pixel_centre_rays()
    level = origins[:, 5, 1] / VOXEL / (volume.shape[1] - 1)  # the field at each row's face
    rows = {
        "none": (level > -0.04) & (level < 0.3 - 0.04),
        "red": (level > 0.3 + 0.04) & (level < 0.7 - 0.04),
        "both": (level > 0.7 + 0.04) & (level < 1.04),
    }
    expected = {"none": np.zeros(4), "red": np.array([0.5, 0.0, 0.0, 0.5]), "both": both}
    for name, where in rows.items():
        assert where.sum() >= 10
        assert np.abs(image[where, 5] - expected[name]).max() <= PROJECTION_ABS, name


@pytest.mark.gpu
@pytest.mark.parametrize("keep_mask", [True, False])
def test_a_field_with_a_hole_halved_for_the_gpu_keeps_its_inside_value(addon, gpu_info, keep_mask):
    # Past the preview's budget a volume is drawn at half resolution: the slotted field's
    # coarse voxels are inside where half their block is, holding the mean of its inside
    # voxels, so the coarse level's edge keeps the value too (the slot's faces stay at 5.5
    # and 9.5). Halved as a plain field, the slot's 0s are averaged in and the edge ramps.
    from volviz.core import multiresolution

    raymarch = addon.gpu_shaders.raymarch
    volume = _slab_with_a_hole()
    budget = volume.data.size * 4 // 2  # the full resolution does not fit, its half does
    shown, level = multiresolution.fit(
        volume if keep_mask else Volume(volume.data, volume.index_to_world), 4096, budget
    )
    assert level == 1 and shown.has_holes == keep_mask
    cam = _down_z(volume, 160)
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(shown, TF), cam, PreviewSettings())
    origins, _ = cam.pixel_centre_rays()
    x_index = origins[1, :, 0] / VOXEL
    inside, _slot = _columns(x_index)
    depth = volume.shape[2] * VOXEL
    expected = homogeneous_slab_radiance(
        TF.color_at(np.array([VALUE]))[0], float(TF.extinction_at(np.array([VALUE]))[0]), depth
    )
    error = np.abs(image[1, inside, :3] - expected).max()
    assert error <= ANALYTIC_SLAB_ABS if keep_mask else error > 10 * ANALYTIC_SLAB_ABS
