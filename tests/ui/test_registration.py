"""One bright voxel at a known world point lands on the same pixel in the
preview, in Cycles and in Mitsuba (the index / world / half-voxel convention)."""

import math

import numpy as np
import pytest

from tolerances import BLENDER_MATRIX_REL, FLOAT32_ROUNDING_ABS, REGISTRATION_PX
from volviz.core import analytic_fields, camera, transfer_function
from volviz.core.effects import Effects
from volviz.core.preview_settings import PreviewSettings
from volviz.reference.image_metrics import weighted_centroid

pytestmark = [pytest.mark.gpu, pytest.mark.cycles, pytest.mark.mitsuba]

SHAPE = (9, 7, 5)
VOXEL = (6, 2, 3)
SIGMA_MAX = 25.0  # 1/m: a dark, well-defined spot against the white environment


def _affine():
    # Anisotropic voxels, rotated 30 degrees about z, translated: any swapped
    # axis, transposed matrix or half-voxel shift moves the spot.
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rotation = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    affine = np.eye(4)
    affine[:3, :3] = rotation @ np.diag([0.15, 0.2, 0.25])
    affine[:3, 3] = (0.3, -0.2, 0.1)
    return affine


@pytest.fixture(scope="module", params=["perspective", "orthographic", "perspective shifted", "orthographic shifted"])
def setup(request):
    volume = analytic_fields.single_voxel(SHAPE, VOXEL, _affine(), value=1.0)
    target = volume.index_to_world_points([VOXEL])[0]
    # Off-centre (about a third of the view), so scale and aspect mistakes move the spot.
    c2w = camera.look_at(target + (2.5, -3.0, 2.0), target + (0.35, 0.25, -0.3))
    # Lens shift (NDC units), different in x and y so a swapped or flipped axis shows.
    shift = (0.3, -0.2) if "shifted" in request.param else (0.0, 0.0)
    if request.param.startswith("perspective"):
        cam = camera.Camera.perspective(c2w, 64, 64, math.radians(25), shift=shift)
    else:  # not square, so a mixed-up aspect ratio shows
        cam = camera.Camera.orthographic(c2w, 72, 48, 1.9, clip_start=0.5, clip_end=20.0, shift=shift)
    expected = cam.project([target])[0]
    return volume, cam, expected


def test_preview(addon, gpu_info, setup):
    volume, cam, expected = setup
    tf = transfer_function.ramp((0.0, 1.0), SIGMA_MAX)
    raymarch = addon.gpu_shaders.raymarch
    image = raymarch.render_offscreen(
        raymarch.VolumeResources.create(volume, tf), cam, PreviewSettings(samples_per_voxel=8.0)
    )
    assert np.linalg.norm(np.subtract(weighted_centroid(image[..., 3]), expected)) < REGISTRATION_PX


def test_cycles(addon, scene, setup, tmp_path):
    volume, cam, expected = setup
    tf = transfer_function.ramp((0.0, 1.0), SIGMA_MAX, color=(0.0, 0.0, 0.0))  # albedo 0: absorption only
    vdb = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "voxel.vdb", [volume])
    addon.addon.bridge.volume_object.create_volume_object(scene.collection, vdb, "density", tf, "voxel")
    blender_camera = addon.addon.bridge.scene_setup.add_camera(scene, cam)
    # Blender's own projection of that camera (sensor fit, shift) is the one we asked for.
    projection = addon.addon.bridge.scene_snapshot.camera_from_blender(scene, blender_camera).projection
    np.testing.assert_allclose(projection, cam.projection, rtol=BLENDER_MATRIX_REL, atol=FLOAT32_ROUNDING_ABS)
    addon.addon.bridge.scene_setup.set_world_color(scene, (1.0, 1.0, 1.0))
    effects = Effects.for_medium(albedo=0.0, emission=False, environment=True)
    addon.addon.bridge.cycles_render.configure_cycles(
        scene, effects, addon.addon.bridge.cycles_render.CyclesSettings(samples=32)
    )
    image = addon.addon.bridge.cycles_render.render_cycles(scene)
    darkness = 1.0 - image[..., :3].mean(axis=-1)
    assert darkness.max() > 0.3, "the voxel must show"
    assert np.linalg.norm(np.subtract(weighted_centroid(darkness), expected)) < REGISTRATION_PX


def test_mitsuba(addon, setup):
    volume, cam, expected = setup
    reference = addon.reference
    tf = transfer_function.ramp((0.0, 1.0), SIGMA_MAX, color=(0.0, 0.0, 0.0))
    scene = reference.mitsuba_scene.ReferenceScene(volume, tf, cam)
    image = reference.mitsuba_render.render_mitsuba(scene, spp=32)
    darkness = 1.0 - image.mean(axis=-1)
    assert darkness.max() > 0.3, "the voxel must show"
    assert np.linalg.norm(np.subtract(weighted_centroid(darkness), expected)) < REGISTRATION_PX


@pytest.mark.parametrize("pixel_aspect", [(1.0, 1.0), (1.5, 1.0), (1.0, 2.0)])
def test_a_blender_camera_with_vertical_sensor_fit_and_shift(addon, scene, gpu_info, tmp_path, pixel_aspect):
    # A camera made in Blender, not from our core values: vertical sensor fit on a landscape
    # image, lens shift, a 35 mm lens, square or non-square pixels (an anamorphic output's
    # pixel aspect). Its projection (read back with Blender's own calc_matrix_camera) must
    # put the voxel at the same pixel in all three renderers.
    import bpy
    from mathutils import Matrix

    volume = analytic_fields.single_voxel(SHAPE, VOXEL, _affine(), value=1.0)
    target = volume.index_to_world_points([VOXEL])[0]
    data = bpy.data.cameras.new("fit")
    data.sensor_fit, data.lens, data.sensor_height = "VERTICAL", 35.0, 24.0
    data.shift_x, data.shift_y = 0.12, -0.08
    obj = bpy.data.objects.new("fit", data)
    obj.matrix_world = Matrix(camera.look_at(target + (2.5, -3.0, 2.0), target + (0.3, 0.2, -0.2)).tolist())
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 80, 48, 100
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = pixel_aspect
    cam = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    expected = cam.project([target])[0]
    assert 0 < expected[0] < 80 and 0 < expected[1] < 48

    raymarch = addon.gpu_shaders.raymarch
    preview = raymarch.render_offscreen(
        raymarch.VolumeResources.create(volume, transfer_function.ramp((0.0, 1.0), SIGMA_MAX)),
        cam,
        PreviewSettings(samples_per_voxel=8.0),
    )
    dark_tf = transfer_function.ramp((0.0, 1.0), SIGMA_MAX, color=(0.0, 0.0, 0.0))
    vdb = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "voxel.vdb", [volume])
    addon.addon.bridge.volume_object.create_volume_object(scene.collection, vdb, "density", dark_tf, "voxel")
    addon.addon.bridge.scene_setup.set_world_color(scene, (1.0, 1.0, 1.0))
    effects = Effects.for_medium(albedo=0.0, emission=False, environment=True)
    addon.addon.bridge.cycles_render.configure_cycles(
        scene, effects, addon.addon.bridge.cycles_render.CyclesSettings(samples=32)
    )
    cycles = 1.0 - addon.addon.bridge.cycles_render.render_cycles(scene)[..., :3].mean(axis=-1)
    reference = addon.reference
    mitsuba = 1.0 - reference.mitsuba_render.render_mitsuba(
        reference.mitsuba_scene.ReferenceScene(volume, dark_tf, cam), spp=32
    ).mean(axis=-1)
    for name, weights in (("preview", preview[..., 3]), ("cycles", cycles), ("mitsuba", mitsuba)):
        assert weights.max() > 0.3, name
        assert np.linalg.norm(np.subtract(weighted_centroid(weights), expected)) < REGISTRATION_PX, name


def _spread(weights: np.ndarray) -> float:
    """The weights' mean square distance from their centroid, px^2."""
    y, x = np.mgrid[0 : weights.shape[0], 0 : weights.shape[1]] + 0.5
    total = weights.sum()
    cx, cy = (weights * x).sum() / total, (weights * y).sum() / total
    return float((weights * ((x - cx) ** 2 + (y - cy) ** 2)).sum() / total)


DOF_SPREAD_REL = {"preview": 0.08, "cycles": 0.15}  # the preview's 32 pinholes; Cycles' noise at 64 spp


def test_depth_of_field_blurs_a_voxel_as_a_thin_lens_in_the_volviz_engine_and_cycles(addon, scene, gpu_info, tmp_path):
    # A dark voxel 4.4 m away, the camera focused at 0.6 of that with an f-stop that makes
    # the thin lens's disk of confusion 4 px in radius: R |d - f| / d on the focus plane.
    # A disk of radius rho adds rho^2 / 2 to an image's mean square spread, in F12 with the
    # VolViz engine (the mean of 32 pinholes over the aperture) and in Cycles alike.

    volume = analytic_fields.single_voxel(SHAPE, VOXEL, _affine(), value=1.0)
    target = volume.index_to_world_points([VOXEL])[0]
    dark_tf = transfer_function.ramp((0.0, 1.0), SIGMA_MAX, color=(0.0, 0.0, 0.0))
    vdb = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "voxel.vdb", [volume])
    addon.addon.bridge.volume_object.create_volume_object(scene.collection, vdb, "density", dark_tf, "voxel")
    eye = target + (2.5, -3.0, 2.0)
    cam = camera.Camera.perspective(camera.look_at(eye, target), 64, 64, math.radians(25), 0.5, 20.0)
    blender_camera = addon.addon.bridge.scene_setup.add_camera(scene, cam)
    addon.addon.bridge.scene_setup.set_world_color(scene, (1.0, 1.0, 1.0))
    distance = float(np.linalg.norm(eye - target))
    focus = 0.6 * distance
    rho = 4.0  # px
    radius = rho * focus * distance / (abs(distance - focus) * cam.projection[0, 0] * cam.width / 2.0)
    lens = blender_camera.data
    lens.dof.focus_distance = focus
    lens.dof.aperture_fstop = lens.lens * 1e-3 / (2.0 * radius)

    def darkness(engine):
        if engine == "preview":
            scene.render.film_transparent = False
            image = addon.addon.bridge.render_setup.render_with_engine(scene)
        else:
            effects = Effects.for_medium(albedo=0.0, emission=False, environment=True)
            addon.addon.bridge.cycles_render.configure_cycles(
                scene, effects, addon.addon.bridge.cycles_render.CyclesSettings(samples=64)
            )
            image = addon.addon.bridge.cycles_render.render_cycles(scene)
        return 1.0 - image[..., :3].mean(axis=-1)

    for engine in ("preview", "cycles"):
        lens.dof.use_dof = False
        sharp = darkness(engine)
        lens.dof.use_dof = True
        blurred = darkness(engine)
        assert sharp.max() > 0.3 and blurred.max() < sharp.max(), engine
        added = _spread(blurred) - _spread(sharp)
        assert added == pytest.approx(rho**2 / 2.0, rel=DOF_SPREAD_REL[engine]), engine
