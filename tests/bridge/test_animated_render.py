"""A keyframed transfer function renders as it animates (the artist's path).

Journey: import a grid through the operator the File > Import menu calls, frame a
camera, keyframe the transfer function's Max Extinction and its range at frames 1
and 10, save and reopen the .blend, then Render Animation (F12's Ctrl+F12) writes
frames 1 and 10. Each must equal a still render of the same scene with that frame's
values set by hand (no animation): the oracle is Cycles itself on the static scene.
"""

from pathlib import Path

import numpy as np

from tolerances import ANIMATED_FRAME_ABS, ANIMATED_FRAMES_DIFFER

KEYS = {1: {"max_extinction": 2.0, "value_max": 2.0}, 10: {"max_extinction": 40.0, "value_max": 1.0}}


def _scene(addon, tmp_path):
    import bpy

    from volviz.core.camera import frame_points
    from volviz.core.effects import Effects

    x, y, z = np.meshgrid(*(np.linspace(-1, 1, 16),) * 3, indexing="ij")
    np.save(tmp_path / "blob.npy", np.exp(-3.0 * (x * x + y * y + z * z)).astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "blob.npy"), use_voxel_size=True, voxel_size=(0.1, 0.1, 0.1)
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    obj.volviz.style = "scattering"  # lit by the white world: the extinction shows
    scene = bpy.context.scene
    corners = addon.core.volume.Volume(np.zeros((16, 16, 16)), np.diag([0.1, 0.1, 0.1, 1.0])).world_corners()
    addon.addon.bridge.scene_setup.add_camera(scene, frame_points(corners, 40, 32))
    addon.addon.bridge.scene_setup.set_world_color(scene, (1.0, 1.0, 1.0), 1.0)
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.8, emission=False, environment=True),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=4, seed=3, threads=1),
    )
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 40, 32, 100
    return scene, obj


def test_render_animation_follows_a_keyframed_transfer_function(addon, scene, tmp_path):
    import bpy

    scene, obj = _scene(addon, tmp_path)
    for frame, values in KEYS.items():
        for key, value in values.items():
            setattr(obj.volviz, key, value)
            obj.keyframe_insert(data_path=f"volviz.{key}", frame=frame)
    name = obj.name
    blend = tmp_path / "animated.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end, scene.frame_step = 1, 10, 9
    scene.render.filepath = str(tmp_path / "anim" / "f_####")
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    animated = {f: addon.addon.bridge.image_files.read_image(tmp_path / "anim" / f"f_{f:04d}.exr") for f in KEYS}

    # The same frames rendered still, the values set by hand on a scene without keyframes.
    obj = bpy.data.objects[name]
    obj.animation_data_clear()
    for frame, values in KEYS.items():
        scene.frame_set(frame)
        for key, value in values.items():
            setattr(obj.volviz, key, value)
        scene.render.filepath = str(tmp_path / "still" / f"f_{frame:04d}.exr")
        bpy.ops.render.render(write_still=True)
        still = addon.addon.bridge.image_files.read_image(Path(scene.render.filepath))
        np.testing.assert_allclose(animated[frame], still, atol=ANIMATED_FRAME_ABS)
    assert np.abs(animated[1] - animated[10]).mean() > ANIMATED_FRAMES_DIFFER
