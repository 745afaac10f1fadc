"""Every import leaves a scene that renders the data on F12 (the artist's path).

* Command line: ``import-grid FILE --blend`` saves an empty scene (no startup cube)
  with a camera that frames the volume, clip start and end around it, a world and a
  key light; ``render --resolution W H`` renders it at that size and the image shows
  the volume (it differs from the world alone inside the volume's projected box).
  The file is nibabel's own test MRI.
* UI: File > Import on Blender's startup scene (cube, light, camera with clip end
  100 m) of a volume 160 m across: the user's objects stay, the scene camera is
  re-aimed so the whole volume is in view and inside its clip range.
"""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from tolerances import VOLUME_SHOWN_MIN_DIFFERENCE
from volviz_objects import volviz_volumes

NIBABEL_DATA = Path(pytest.importorskip("nibabel").__file__).parent / "tests" / "data"


def _last_json(done):
    return json.loads(done.stdout.strip().splitlines()[-1])


def _in_view(addon, scene, corners) -> np.ndarray:
    """The corners' pixel positions, asserting each is in the image and inside the clip range."""
    camera = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    pixels = camera.project(corners)
    assert (pixels[:, 0] >= 0).all() and (pixels[:, 0] <= camera.width).all(), pixels
    assert (pixels[:, 1] >= 0).all() and (pixels[:, 1] <= camera.height).all(), pixels
    view = (np.c_[corners, np.ones(len(corners))] @ np.linalg.inv(camera.camera_to_world).T)[:, :3]
    depth = -view[:, 2]
    data = scene.camera.data
    assert (depth > data.clip_start).all() and (depth < data.clip_end).all(), (depth, data.clip_start, data.clip_end)
    return pixels


def _box_mask(pixels, width, height) -> np.ndarray:
    lo, hi = np.floor(pixels.min(axis=0)).astype(int), np.ceil(pixels.max(axis=0)).astype(int)
    mask = np.zeros((height, width), bool)
    mask[max(lo[1], 0) : hi[1], max(lo[0], 0) : hi[0]] = True
    return mask


def _load_rgb(addon, path) -> np.ndarray:
    return addon.addon.bridge.image_files.read_image(path)[..., :3]


def test_import_grid_blend_renders_the_volume_at_the_size_asked(volviz, addon, tmp_path):
    import bpy

    source = tmp_path / "anatomical.nii"
    shutil.copy(NIBABEL_DATA / "anatomical.nii", source)
    imported = volviz(
        "import-grid", source, "--out", tmp_path / "brain.vdb", "--blend", tmp_path / "brain.blend", "--json"
    )
    (grid,) = _last_json(imported)["grids"]
    # the MRI's millimetres, placed 10x (voxels under 1 cm are): a world unit is 1 cm of the file
    assert (grid["file_length_unit"], grid["world_scale"]) == ("mm", 1e-2)
    size = ("--resolution", "48", "40")
    rendered_run = volviz(
        "render",
        tmp_path / "brain.blend",
        "--engine",
        "cycles",
        "--spp",
        "8",
        *size,
        "--out",
        tmp_path / "brain.png",
        "--json",
    )
    rendered = _last_json(rendered_run)
    assert rendered["outputs"]["images"] == [str(tmp_path / "brain.png")]
    # Blender's set-up, save and log lines and the GPU driver's start-up lines stay off the terminal.
    for done in (imported, rendered_run):
        said = done.stdout + done.stderr
        for noise in ("EGL", "ATTENTION", "Saved as", "Read blend", "STATUS", "Preferences saved"):
            assert noise not in said, (noise, said[-2000:])

    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "brain.blend"))
    scene = bpy.context.scene
    assert not [o.name for o in scene.objects if o.type == "MESH"], "the startup cube came along"
    (obj,) = volviz_volumes(scene)
    scene.render.resolution_x, scene.render.resolution_y = 48, 40
    volume = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "brain.vdb")[0]
    corners = volume.world_corners() @ np.array(obj.matrix_world)[:3, :3].T + np.array(obj.matrix_world)[:3, 3]
    pixels = _in_view(addon, scene, corners)

    image = _load_rgb(addon, tmp_path / "brain.png")
    assert image.shape == (40, 48, 3)
    obj.volviz.max_extinction = 1e-9  # the same camera's view of the world and light alone
    volviz_png = tmp_path / "world.png"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "world.blend"))
    volviz("render", tmp_path / "world.blend", "--engine", "cycles", "--spp", "8", "--out", volviz_png)
    world = _load_rgb(addon, volviz_png)
    inside = _box_mask(pixels, 48, 40)
    assert np.abs(image - world)[inside].mean() > VOLUME_SHOWN_MIN_DIFFERENCE


def test_ui_import_frames_the_startup_camera_and_keeps_the_users_objects(addon, tmp_path):
    import bpy

    bpy.ops.wm.read_homefile(use_factory_startup=True)  # the cube, the light, the camera
    before = {o.name for o in bpy.context.scene.objects}
    x, y, z = np.meshgrid(*(np.linspace(-1, 1, 16),) * 3, indexing="ij")
    np.save(tmp_path / "big.npy", np.exp(-2.0 * (x * x + y * y + z * z)).astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "big.npy"), use_voxel_size=True, voxel_size=(10.0, 10.0, 10.0)
    ) == {"FINISHED"}
    scene = bpy.context.scene
    assert before <= {o.name for o in scene.objects}, "the import deleted the user's objects"
    assert scene.camera.name == "Camera"  # the user's camera, re-aimed
    volume = bpy.context.active_object
    assert volume.type == "VOLUME"
    corners = np.array([(a, b, c) for a in (0, 150.0) for b in (0, 150.0) for c in (0, 150.0)])
    scene.render.resolution_percentage = 100
    _in_view(addon, scene, corners)

    # Saved, reopened, F12 (Cycles): the volume shows where it was framed.
    from volviz.core.effects import Effects

    name = volume.name
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "startup.blend"))
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "startup.blend"))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 48, 27
    cycles = addon.addon.bridge.cycles_render
    cycles.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.8, emission=False, environment=True),
        cycles.CyclesSettings(samples=8, seed=1),
    )
    pixels = _in_view(addon, scene, corners)
    shown = cycles.render_cycles(scene)[..., :3]
    bpy.data.objects[name].volviz.max_extinction = 1e-9  # the same view without the volume
    world = cycles.render_cycles(scene)[..., :3]
    inside = _box_mask(pixels, 48, 27)
    assert np.abs(shown - world)[inside].mean() > VOLUME_SHOWN_MIN_DIFFERENCE
