"""Several isosurfaces of one volume: every crossing of each surface refined,
shaded and composited front to back by its opacity; from the panel (Add Isosurface), the
command line (--isosurface) and the core, against the analytic radii of nested spheres."""

import numpy as np
import pytest
from test_cli import _last_json, _read_exr

from tolerances import FLOAT32_ROUNDING_ABS, ISO_ENGINE_VS_PREVIEW_ABS, ISO_SURFACE_VOXELS, PREVIEW_EXR_VS_OFFSCREEN_ABS
from volviz.core import analytic_fields, camera, transfer_function
from volviz.core.preview_settings import PreviewSettings
from volviz.core.volume import Volume, affine_from_voxel_size
from volviz_objects import volviz_volumes

pytestmark = pytest.mark.gpu


def _nested_spheres():
    """A field rising towards a centre (0.6 minus the distance): the surfaces of 0 and 0.3
    are spheres of radius 0.6 and 0.3, on anisotropic voxels."""
    shape = np.array([40, 36, 44])
    size = np.array([1.6, 1.5, 1.7])
    affine = affine_from_voxel_size(size / shape, origin=-size / 2 + size / shape / 2)
    centre = np.array([0.03, -0.02, 0.01])
    p = analytic_fields.grid_points(tuple(shape), affine)
    return Volume((0.6 - np.linalg.norm(p - centre, axis=-1)).astype(np.float32), affine), centre


def test_several_isosurfaces_land_on_both_radii_and_composite_in_depth_order(addon, gpu_info):
    volume, centre = _nested_spheres()
    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create(volume, transfer_function.constant((-1.0, 1.0), 1.0))
    cam = camera.Camera.orthographic(camera.look_at((1.2, -1.8, 1.0), (0, 0, 0)), 48, 48, 1.5, 0.5, 10.0)
    red, green = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)

    def draw(outer_opacity):
        settings = PreviewSettings(
            mode="iso", shading=False, isosurfaces=((0.0, red, outer_opacity), (0.3, green, 1.0))
        )
        return raymarch.offscreen_layers(
            cam, lambda v, p: raymarch.draw_volumes([(resources, np.eye(4), settings)], v, p)
        )

    origins, dirs = cam.pixel_centre_rays()
    voxel = min(volume.voxel_size)
    # The depth written is the first surface seen: the outer one, or with it invisible, the inner one.
    for opacity, radius in ((0.5, 0.6), (0.0, 0.3)):
        image, depth = draw(opacity)
        hit = depth < 1.0
        assert hit.sum() > 100
        points = origins + _along_ray(cam, depth)[..., None] * dirs
        error = np.abs(np.linalg.norm(points[hit] - centre, axis=-1) - radius)
        assert error.max() < ISO_SURFACE_VOXELS * voxel, (opacity, error.max() / voxel)
    # Front to back: half the red shell, then the green core behind it; through the shell
    # alone, its front and back halves (0.5 + 0.25 of red).
    image, _ = draw(0.5)
    distance = np.linalg.norm(np.cross(origins - centre, dirs), axis=-1)  # of each ray from the centre
    core, shell = distance < 0.25, (distance > 0.35) & (distance < 0.55)
    np.testing.assert_allclose(
        image[core], np.broadcast_to((0.5, 0.5, 0.0, 1.0), image[core].shape), atol=FLOAT32_ROUNDING_ABS
    )
    np.testing.assert_allclose(
        image[shell], np.broadcast_to((0.75, 0.0, 0.0, 0.75), image[shell].shape), atol=FLOAT32_ROUNDING_ABS
    )


def _along_ray(cam, ndc_depth):
    """World distance along each pixel's ray (from its near-plane origin) of a depth buffer."""
    ndc = np.asarray(ndc_depth, np.float64) * 2.0 - 1.0
    h, w = ndc.shape
    py, px = np.mgrid[0:h, 0:w] + 0.5
    x = 2.0 * px / w - 1.0
    y = 1.0 - 2.0 * py / h
    inverse = np.linalg.inv(cam.projection @ cam.view_matrix)
    clip = np.stack([x, y, ndc, np.ones_like(x)], axis=-1) @ inverse.T
    points = clip[..., :3] / clip[..., 3:]
    origins, dirs = cam.pixel_centre_rays()
    return np.sum((points - origins) * dirs, axis=-1)


def test_volviz_preview_draws_several_isosurfaces(volviz, addon, tmp_path):
    # From the command line: two surfaces of nested spheres, the outer half transparent; the
    # EXR is the in-process draw of the same surfaces (the test above checks that one).
    volume, _ = _nested_spheres()
    np.save(tmp_path / "s.npy", volume.data)
    volviz("import-grid", tmp_path / "s.npy", "--out", tmp_path / "s.vdb", "--voxel-size", *map(str, volume.voxel_size))
    args = ("preview", tmp_path / "s.vdb", "--out", tmp_path / "i.exr", "--width", "40", "--height", "40")
    out = _last_json(
        volviz(*args, "--mode", "iso", "--isosurface", "0:1,0,0:0.5", "--isosurface", "0.3:0,1,0", "--json")
    )
    assert out["inputs"]["isosurfaces"] == [[0.0, [1.0, 0.0, 0.0], 0.5], [0.3, [0.0, 1.0, 0.0], 1.0]]
    image = _read_exr(tmp_path / "i.exr")
    cam = camera.Camera(np.array(out["camera"]["camera_to_world"]), np.array(out["camera"]["projection"]), 40, 40)
    (read,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "s.vdb")
    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create(read, transfer_function.constant((-1.0, 1.0), 1.0))
    settings = PreviewSettings(mode="iso", isosurfaces=((0.0, (1, 0, 0), 0.5), (0.3, (0, 1, 0), 1.0)))
    np.testing.assert_allclose(
        image, raymarch.render_offscreen(resources, cam, settings), atol=PREVIEW_EXR_VS_OFFSCREEN_ABS
    )
    assert image[..., 1].max() > 0.2 and image[..., 0].max() > 0.4  # both surfaces seen
    done = volviz(*args, "--mode", "mip", "--isosurface", "0.1", expect=2)
    assert "--mode iso" in done.stderr


def test_add_isosurface_in_the_panel_and_f12_draws_both(addon, scene, gpu_info, tmp_path):
    # The user's path: import the grid, iso mode, Add Isosurface, set the surfaces as skin
    # and bone are set (the outer one half see-through), save, reopen, F12 with the VolViz
    # engine; the oracle is the core draw of the same surfaces through the scene's camera.
    import bpy

    volume, _ = _nested_spheres()
    np.save(tmp_path / "s.npy", volume.data)
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "s.npy"), use_voxel_size=True, voxel_size=volume.voxel_size
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    obj.volviz.preview_mode = "iso"
    obj.volviz.iso_value, obj.volviz.iso_opacity = 0.0, 0.5
    assert bpy.ops.volviz.add_isosurface() == {"FINISHED"}
    item = obj.volviz.more_isosurfaces[0]
    item.value, item.color, item.opacity = 0.3, (0.1, 0.9, 0.2), 1.0
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "iso.blend"))
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "iso.blend"))
    scene = bpy.context.scene
    obj = volviz_volumes(scene)[0]
    assert len(obj.volviz.more_isosurfaces) == 1
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 40, 32, 100
    scene.render.film_transparent = True
    image = addon.addon.bridge.render_setup.render_with_engine(scene)
    cam = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    raymarch = addon.gpu_shaders.raymarch
    (read,) = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath))
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    resources = raymarch.VolumeResources.create(read, tf)
    skin = tuple(float(c) for c in tf.classify([0.0])[0][0])
    settings = PreviewSettings(
        mode="iso", samples_per_voxel=obj.volviz.samples_per_voxel,
        isosurfaces=((0.0, skin, 0.5), (0.3, (0.1, 0.9, 0.2), 1.0)),
    )  # fmt: skip
    expected = raymarch.render_offscreen(resources, cam, settings, np.array(obj.matrix_world))
    assert expected[..., 1].max() > 0.3  # the inner surface shows through the outer
    np.testing.assert_allclose(image, expected, atol=ISO_ENGINE_VS_PREVIEW_ABS)
