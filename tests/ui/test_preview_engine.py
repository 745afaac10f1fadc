"""F12 with the VolViz render engine equals ``volviz preview`` from the same camera.

Journey: an anisotropic grid imported through the operator the File >
Import menu calls, the scene camera placed where ``volviz preview`` put its own,
the VolViz engine chosen, F12 (``bpy.ops.render.render``) in each preview mode. The
oracle is the command line's own image (``volviz preview --camera``, run in this
session: the same renderer reached through argparse, the .vdb file and the default
transfer function, none of the scene), within ``ENGINE_VS_PREVIEW_ABS``. Render
Animation with a moving camera is checked frame by frame the same way; stereo views, the
Depth pass and bad scenes on their own.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tolerances import (
    CAMERA_ROUNDING_ABS,
    ENGINE_VS_PREVIEW_ABS,
    ISO_SURFACE_VOXELS,
    STEREO_CONVERGENCE_PX,
    STEREO_PARALLEL_DISPARITY_REL,
)

pytestmark = pytest.mark.gpu

SIZE = (48, 36)
VOXEL = (0.1, 0.08, 0.12)


def _grid(tmp_path):
    """An off-centre blob with a ridge on an anisotropic grid, imported as a VolViz volume."""
    import bpy

    i, j, k = np.meshgrid(np.arange(20), np.arange(16), np.arange(12), indexing="ij")
    x, y, z = i * VOXEL[0], j * VOXEL[1], k * VOXEL[2]
    field = np.exp(-((x - 0.8) ** 2 + (y - 0.7) ** 2 + (z - 0.6) ** 2) / 0.2) + 0.4 * np.exp(-((x - 1.4) ** 2) / 0.01)
    np.save(tmp_path / "blob.npy", field.astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "blob.npy"), use_voxel_size=True, voxel_size=VOXEL, frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    return obj, bpy.path.abspath(obj.data.filepath)


def _cli_preview(addon, capsys, vdb, out, *args):
    """``volviz preview`` as the command line runs it: (image, its JSON report)."""
    capsys.readouterr()
    status = addon.cli.command_line.main(["preview", str(vdb), "--out", str(out), "--json", *map(str, args)])
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert status == 0, report
    return addon.addon.bridge.image_files.read_image(out), report


def _camera_file(addon, scene, path):
    """The scene camera as ``volviz preview --camera`` reads it (the --json report's form)."""
    camera = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    path.write_text(
        json.dumps(
            {
                "camera_to_world": camera.camera_to_world.tolist(),
                "projection": camera.projection.tolist(),
                "width": camera.width,
                "height": camera.height,
            }
        )
    )
    return path


def _use_engine(scene):
    scene.render.engine = "VOLVIZ"
    scene.render.film_transparent = True  # premultiplied RGBA, as volviz preview writes
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100


CENTRE = np.array([0.95, 0.6, 0.66])


def _add_camera(addon, scene, eye, fov_degrees=35.0):
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(eye, CENTRE), *SIZE, math.radians(fov_degrees), 0.5, 20.0
    )
    return addon.addon.bridge.scene_setup.add_camera(scene, camera)


@pytest.mark.parametrize("mode", ["composite", "mip", "minip", "average", "iso", "dvt"])
def test_f12_equals_volviz_preview_in_every_mode(addon, scene, gpu_info, tmp_path, capsys, mode):
    obj, vdb = _grid(tmp_path)
    _add_camera(addon, scene, CENTRE + (2.5, -3.0, 1.5))
    obj.volviz.preview_mode = mode
    obj.volviz.iso_value = 0.5
    _use_engine(scene)
    image = addon.addon.bridge.render_setup.render_with_engine(scene)
    camera = _camera_file(addon, scene, tmp_path / "camera.json")
    expected, _ = _cli_preview(
        addon, capsys, vdb, tmp_path / "cli.exr", "--camera", camera, "--mode", mode, "--iso", 0.5
    )
    assert image.shape == expected.shape == (SIZE[1], SIZE[0], 4)
    assert expected[..., 3].max() > 0.2, "the view must show the volume"
    np.testing.assert_allclose(image, expected, rtol=0, atol=ENGINE_VS_PREVIEW_ABS)


def test_render_animation_with_a_moving_camera_equals_volviz_preview_per_frame(
    addon, scene, gpu_info, tmp_path, capsys
):
    import bpy

    _obj, vdb = _grid(tmp_path)
    _use_engine(scene)
    eyes = {1: CENTRE + (2.5, -3.0, 1.5), 4: CENTRE + (-3.2, -1.8, 2.2)}
    camera_obj = _add_camera(addon, scene, eyes[1])
    for frame, eye in eyes.items():
        camera = addon.core.camera.Camera.perspective(
            addon.core.camera.look_at(eye, CENTRE), *SIZE, math.radians(35), 0.5, 20.0
        )
        addon.addon.bridge.scene_setup.place_camera(scene, camera_obj, camera)
        camera_obj.keyframe_insert("location", frame=frame)
        camera_obj.keyframe_insert("rotation_euler", frame=frame)
    blend = tmp_path / "moving.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end, scene.frame_step = 1, 4, 3
    scene.render.filepath = str(tmp_path / "anim" / "f_####")
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.exr_codec = "OPEN_EXR", "32", "ZIP"
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    frames = {}
    for frame in eyes:
        scene.frame_set(frame)
        camera = _camera_file(addon, scene, tmp_path / f"camera_{frame}.json")
        expected, _ = _cli_preview(addon, capsys, vdb, tmp_path / f"cli_{frame}.exr", "--camera", camera)
        frames[frame] = addon.addon.bridge.image_files.read_image(tmp_path / "anim" / f"f_{frame:04d}.exr")
        np.testing.assert_allclose(frames[frame], expected, rtol=0, atol=ENGINE_VS_PREVIEW_ABS)
    assert np.abs(frames[1] - frames[4]).max() > 0.1, "the camera moved: the frames must differ"


def test_stereo_views_are_the_two_eyes(addon, scene, gpu_info, tmp_path):
    """Blender's multiview with parallel eyes: each view equals the preview from the camera
    moved half the interocular distance along its own x axis (``raymarch.render_stereo``),
    up to the float32 rounding of Blender's eye matrices."""
    import bpy

    obj, _vdb = _grid(tmp_path)
    _use_engine(scene)
    camera_obj = _add_camera(addon, scene, CENTRE + (1.5, -2.0, 1.0), 40.0)
    stereo = camera_obj.data.stereo
    # Blender's default pivot is the left eye (the camera is the left eye); centred here.
    stereo.convergence_mode, stereo.interocular_distance, stereo.pivot = "PARALLEL", 0.3, "CENTER"
    scene.render.use_multiview, scene.render.views_format = True, "STEREO_3D"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.exr_codec = "OPEN_EXR", "32", "ZIP"
    settings.views_format = "INDIVIDUAL"
    scene.render.filepath = str(tmp_path / "eye")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    left, right = (addon.addon.bridge.image_files.read_image(tmp_path / f"eye_{side}.exr") for side in "LR")
    scene.view_layers[0].update()
    resources = addon.addon.ui.preview_engine.step_resources(obj, scene.frame_current)
    settings = addon.addon.bridge.object_settings.preview_settings_of(obj, resources.volume)
    items = [(resources, np.array(obj.matrix_world), settings)]
    expected = addon.gpu_shaders.raymarch.render_stereo(
        items, addon.addon.bridge.scene_snapshot.camera_from_blender(scene), interocular=0.3
    )
    for image, want in zip((left, right), expected, strict=True):
        np.testing.assert_allclose(image, want, rtol=0, atol=CAMERA_ROUNDING_ABS)
    assert np.abs(left - right).max() > 0.05, "the eyes must see different images"


def _blob_at_convergence(addon, scene, tmp_path, mode):
    """Stereo renders (left, right) of a small blob that sits at the cameras' convergence
    distance straight ahead, with ``mode`` convergence."""
    import bpy

    n, voxel = 24, 0.05
    i = (np.arange(n) - (n - 1) / 2) * voxel
    x, y, z = np.meshgrid(i, i, i, indexing="ij")
    np.save(tmp_path / "dot.npy", np.exp(-(x * x + y * y + z * z) / 0.01).astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "dot.npy"), use_voxel_size=True, voxel_size=(voxel,) * 3, frame_camera=False
    ) == {"FINISHED"}
    _use_engine(scene)
    centre = np.full(3, (n - 1) / 2 * voxel)
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(centre + (0.0, -3.0, 0.0), centre), *SIZE, math.radians(40), 0.5, 20.0
    )
    stereo = addon.addon.bridge.scene_setup.add_camera(scene, camera).data.stereo
    stereo.convergence_mode, stereo.convergence_distance, stereo.interocular_distance = mode, 3.0, 0.3
    stereo.pivot = "CENTER"
    scene.render.use_multiview, scene.render.views_format = True, "STEREO_3D"
    settings = scene.render.image_settings
    settings.file_format, settings.color_depth, settings.exr_codec = "OPEN_EXR", "32", "ZIP"
    settings.views_format = "INDIVIDUAL"
    scene.render.filepath = str(tmp_path / f"dot_{mode}")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    return [addon.addon.bridge.image_files.read_image(tmp_path / f"dot_{mode}_{side}.exr") for side in "LR"]


def _centroid_x(image) -> float:
    weight = image[..., 3]
    return float((weight * (np.arange(image.shape[1]) + 0.5)).sum() / weight.sum())


def test_off_axis_stereo_converges_at_the_convergence_distance(addon, scene, gpu_info, tmp_path):
    """Off-axis eyes (Blender's default) shift their lenses so that a point at the
    convergence distance lands on the same pixel in both (zero disparity); parallel eyes see
    it f b / D pixels apart (f the focal length in pixels, b the interocular distance)."""
    left, right = _blob_at_convergence(addon, scene, tmp_path, "OFFAXIS")
    assert _centroid_x(left) == pytest.approx(_centroid_x(right), abs=STEREO_CONVERGENCE_PX)
    left, right = _blob_at_convergence(addon, scene, tmp_path, "PARALLEL")
    focal_px = SIZE[0] / 2 / math.tan(math.radians(40) / 2)
    assert _centroid_x(left) - _centroid_x(right) == pytest.approx(
        focal_px * 0.3 / 3.0, rel=STEREO_PARALLEL_DISPARITY_REL
    )


def test_depth_pass_is_the_distance_to_the_isosurface(addon, scene, gpu_info, tmp_path):
    """A sphere of radius R seen head-on: the Depth pass at the centre pixel is the camera's
    distance to the centre minus R (iso mode), and BACKGROUND_DEPTH off the sphere and in
    composite mode (volumes have no surface depth)."""
    import bpy

    n, voxel, radius = 32, 0.05, 0.5
    i = (np.arange(n) - (n - 1) / 2) * voxel
    x, y, z = np.meshgrid(i, i, i, indexing="ij")
    np.save(tmp_path / "sphere.npy", (radius - np.sqrt(x * x + y * y + z * z)).astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "sphere.npy"), use_voxel_size=True, voxel_size=(voxel,) * 3, frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    obj.volviz.preview_mode, obj.volviz.iso_value = "iso", 0.0
    centre = np.full(3, (n - 1) / 2 * voxel)
    distance = 3.0
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(centre + (0.0, -distance, 0.0), centre), 33, 33, math.radians(30), 0.5, 20.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, camera)
    scene.render.resolution_x = scene.render.resolution_y = 33
    engine = addon.addon.ui.preview_engine
    cam = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)

    def depth_pass():
        obj.update_tag()  # a fresh evaluated copy, as F12's own depsgraph has
        return engine.render_view(engine.frame_drawable(bpy.context.evaluated_depsgraph_get()), cam, None)[1]

    depth = depth_pass()
    assert depth[16, 16] == pytest.approx(distance - radius, abs=ISO_SURFACE_VOXELS * voxel)
    assert depth[0, 0] == engine.BACKGROUND_DEPTH
    obj.volviz.preview_mode = "composite"
    assert np.all(depth_pass() == engine.BACKGROUND_DEPTH)


def test_a_scene_without_a_camera_is_an_error_not_a_crash(addon, scene, gpu_info, tmp_path):
    import bpy

    _grid(tmp_path)
    scene.camera = None
    _use_engine(scene)
    with pytest.raises(RuntimeError, match="no camera"):
        bpy.ops.render.render(write_still=False)


def test_a_panoramic_camera_is_refused_by_the_preview_not_drawn_as_a_perspective(addon, scene, gpu_info, tmp_path):
    # Blender hands a panoramic camera a perspective matrix; drawn through it, F12 with the
    # VolViz engine would show another view than Cycles'. It is an error naming the camera,
    # and an animation's legend over a Cycles frame keeps its colour bar (no scale bar: no
    # one length a pixel).
    import bpy

    _grid(tmp_path)
    _add_camera(addon, scene, CENTRE + (0.0, -4.0, 0.0))
    scene.camera.data.type = "PANO"
    scene.camera.data.panorama_type = "EQUIRECTANGULAR"
    _use_engine(scene)
    with pytest.raises(RuntimeError, match=f"{scene.camera.name}: is a panoramic camera \\(equirectangular\\)"):
        bpy.ops.render.render(write_still=False)
    settings = scene.volviz_legend
    settings.show_color_bar, settings.show_scale_bar, settings.in_renders = True, True, True
    scene.render.filepath = str(tmp_path / "pano_")
    frame = Path(bpy.path.abspath(scene.render.frame_path(frame=scene.frame_current)))
    addon.addon.bridge.image_files.save_image(frame, np.zeros((120, 200, 4), np.float32))
    addon.addon.bridge.legends.on_render_write(scene)
    assert addon.addon.bridge.image_files.read_image(frame)[..., 3].max() > 0.5  # the colour bar, laid over the frame


def test_volviz_render_with_the_preview_engine_is_f12(addon, scene, gpu_info, tmp_path, volviz):
    """``volviz render --engine preview`` on a saved scene (a subprocess, as a user runs it)
    gives F12's image: an isosurface, which only the VolViz engine renders."""
    import bpy

    obj, _vdb = _grid(tmp_path)
    _add_camera(addon, scene, CENTRE + (2.5, -3.0, 1.5))
    obj.volviz.preview_mode, obj.volviz.iso_value = "iso", 0.5
    _use_engine(scene)
    scene.render.engine = "CYCLES"  # the command line picks the engine, whatever the scene's
    blend = tmp_path / "iso.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    expected = addon.addon.bridge.render_setup.render_with_engine(scene)
    volviz("render", blend, "--engine", "preview", "--out", tmp_path / "iso.exr")
    image = addon.addon.bridge.image_files.read_image(tmp_path / "iso.exr")
    np.testing.assert_allclose(image[..., :3], expected[..., :3], rtol=0, atol=ENGINE_VS_PREVIEW_ABS)
    refused = volviz("render", blend, "--engine", "preview", "--spp", "4", "--out", tmp_path / "x.exr", expect=2)
    assert "--spp" in refused.stderr and not (tmp_path / "x.exr").exists()


def test_volviz_render_clip_plane_cuts_as_volviz_preview_does(addon, scene, gpu_info, tmp_path, capsys):
    """`volviz render --clip-plane` (an Empty per plane, cutting every volume of the scene)
    gives the image `volviz preview --clip-plane` gives from the same camera."""
    import bpy

    _obj, vdb = _grid(tmp_path)
    _add_camera(addon, scene, CENTRE + (2.5, -3.0, 1.5))
    _use_engine(scene)
    camera = _camera_file(addon, scene, tmp_path / "camera.json")
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    plane = "0.3,-0.2,1,-0.7"  # keep 0.3 x - 0.2 y + z >= 0.7
    expected, _ = _cli_preview(addon, capsys, vdb, tmp_path / "cli.exr", "--camera", camera, "--clip-plane", plane)
    whole, _ = _cli_preview(addon, capsys, vdb, tmp_path / "whole.exr", "--camera", camera)
    assert np.abs(expected - whole).max() > 0.05, "the plane must cut the view"
    capsys.readouterr()
    status = addon.cli.command_line.main(
        ["render", str(blend), "--engine", "preview", "--clip-plane", plane, "--out", str(tmp_path / "r.exr")]
    )
    assert status == 0, capsys.readouterr()
    image = addon.addon.bridge.image_files.read_image(tmp_path / "r.exr")
    # volviz render writes the frame over the world (black here): the premultiplied colour.
    np.testing.assert_allclose(image[..., :3], expected[..., :3], rtol=0, atol=CAMERA_ROUNDING_ABS)
