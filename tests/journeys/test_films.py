"""Films, as an artist makes them from the command line: a turntable, keyed looks, an MP4 and
a render farm, each through ``volviz`` (its commands run in this session) on a scene saved
by ``import-grid --blend``, checked on the frames:

* a turntable's frames are what ``volviz preview`` draws from each frame's camera;
* a frame of a keyed TF range and a swept clip plane is the still with them set by hand, in
  the VolViz engine and in Cycles (the same seed);
* an MP4 holds its frames at its size, and one that cannot be written is refused first;
* a farm of 2 local Dask workers, one killed mid-way, renders the serial frames, and a rerun
  with Overwrite off renders nothing again.
"""

import math
import os
import signal

import numpy as np
import pytest

from tolerances import KEYED_VS_HAND_FRAME_ABS, ORBIT_FRAME_VS_PREVIEW_ABS, SAME_STEP_VS_OTHER_RATIO
from volviz_objects import volviz_volumes

pytestmark = [pytest.mark.gpu]

SIZE = (48, 36)


@pytest.fixture
def saved_scene(addon, gpu_info, tmp_path):
    """A blob imported with ``import-grid --blend`` (the VolViz engine, no look); its paths."""
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (20, 16, 12)), indexing="ij")
    field = np.exp(-((axes[0] - 0.2) ** 2 + axes[1] ** 2 * 2 + (axes[2] + 0.1) ** 2) * 3).astype(np.float32)
    field[14:, :, :] *= 0.3  # a step, so a turn shows
    np.save(tmp_path / "blob.npy", field)
    blend, vdb = tmp_path / "blob.blend", tmp_path / "blob.vdb"
    command = ["import-grid", str(tmp_path / "blob.npy"), "--out", str(vdb), "--voxel-size", "0.01"]
    assert (
        addon.cli.command_line.main([*command, "--blend", str(blend), "--look", "none", "--render-engine", "preview"])
        == 0
    )
    _edit(blend, _transparent_at_size)
    return blend, vdb


def _edit(blend, change):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    change(bpy.context.scene)
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))


def _transparent_at_size(scene):
    scene.render.film_transparent = True  # premultiplied RGB, as volviz preview writes
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100


def _read(addon, path):
    return addon.addon.bridge.image_files.read_image(path)


def test_a_turntable_shows_what_volviz_preview_draws_from_each_frames_camera(addon, saved_scene, tmp_path):
    import bpy

    blend, vdb = saved_scene
    main = addon.cli.command_line.main
    out = tmp_path / "orbit_####.exr"
    assert (
        main(["render", str(blend), "--engine", "preview", "--frames", "1-4", "--orbit", "360", "--out", str(out)]) == 0
    )
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    start = np.array(scene.camera.matrix_world)
    fov = math.degrees(scene.camera.data.angle)
    centre = addon.addon.bridge.keyframes.volumes_centre(scene)
    frames = addon.core.camera_paths.orbit(start, centre, 360.0, 4)
    seen = []
    for k, m in enumerate(frames):
        eye, up = m[:3, 3], m[:3, 1]
        target = eye - m[:3, 2]
        drawn = tmp_path / f"preview_{k}.exr"
        view = [",".join(f"{v:.12g}" for v in vector) for vector in (eye, target, up)]
        command = ["preview", str(vdb), "--out", str(drawn), "--width", str(SIZE[0]), "--height", str(SIZE[1])]
        assert main([*command, f"--eye={view[0]}", f"--target={view[1]}", f"--up={view[2]}", f"--fov={fov:.12g}"]) == 0
        frame = _read(addon, tmp_path / f"orbit_{k + 1:04d}.exr")
        np.testing.assert_allclose(frame[..., :3], _read(addon, drawn)[..., :3], atol=ORBIT_FRAME_VS_PREVIEW_ABS)
        seen.append(frame)
    assert np.abs(seen[0] - seen[2]).max() > 0.05, "half a turn shows the blob from the other side"


def _by_hand(lo, hi, plane_offset):
    def change(scene):
        obj = volviz_volumes(scene)[0]
        obj.volviz.value_min, obj.volviz.value_max = lo, hi
        plane = obj.volviz.clip_plane
        normal = np.array(plane.matrix_world)[:3, 2]
        plane.location = tuple(np.array(plane.location) + plane_offset * normal / np.linalg.norm(normal))

    return change


def _with_clip_plane(addon):
    def change(scene):
        obj = volviz_volumes(scene)[0]
        clip_planes, object_material = addon.addon.bridge.clip_planes, addon.addon.bridge.object_material
        plane = clip_planes.plane_empty(scene.collection, (1.0, 0.0, 0.0, -0.04), "Cut")
        assert clip_planes.attach_clip_plane(obj, plane)
        object_material.refresh_material(obj)

    return change


@pytest.mark.cycles
def test_a_keyed_tf_range_and_clip_plane_render_as_the_stills_set_by_hand(addon, saved_scene, tmp_path):
    import bpy

    blend, _vdb = saved_scene
    main = addon.cli.command_line.main
    _edit(blend, _with_clip_plane(addon))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    obj = volviz_volumes(bpy.context.scene)[0]
    lo, hi = obj.volviz.value_min, obj.volviz.value_max
    animated = tmp_path / "animated.blend"
    keyed = ["--tf-range", str(lo), str(hi), str(lo + 0.4 * (hi - lo)), str(hi), "--sweep-clip-plane", "0.08"]
    assert main(["animate", str(blend), "--frames", "1-5", *keyed, "--out", str(animated)]) == 0
    # Frame 3 of 5 is halfway: Min halfway to its end, the plane moved 0.04.
    still = tmp_path / "still.blend"
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    _by_hand(lo + 0.2 * (hi - lo), hi, 0.04)(bpy.context.scene)
    bpy.ops.wm.save_as_mainfile(filepath=str(still))
    for engine, spp in (("preview", []), ("cycles", ["--spp", "4"])):
        keyed_frame, hand_frame = tmp_path / f"keyed_{engine}.exr", tmp_path / f"hand_{engine}.exr"
        assert (
            main(["render", str(animated), "--engine", engine, "--frames", "3-3", *spp, "--out", str(keyed_frame)]) == 0
        )
        # The still rendered as frame 3 too: Cycles' seed is the frame.
        assert main(["render", str(still), "--engine", engine, "--frames", "3-3", *spp, "--out", str(hand_frame)]) == 0
        a, b = _read(addon, keyed_frame), _read(addon, hand_frame)
        np.testing.assert_allclose(a, b, atol=KEYED_VS_HAND_FRAME_ABS, err_msg=engine)
        first = tmp_path / f"first_{engine}.exr"
        assert main(["render", str(animated), "--engine", engine, "--frames", "1-1", *spp, "--out", str(first)]) == 0
        assert np.abs(_read(addon, first) - a).max() > 0.02, f"{engine}: the keys must move the look"


def test_a_film_holds_its_frames_at_its_size_and_one_that_cannot_be_written_is_refused_first(
    addon, saved_scene, tmp_path, capsys
):
    blend, _vdb = saved_scene
    main = addon.cli.command_line.main
    film = tmp_path / "films" / "orbit.mp4"
    assert (
        main(["render", str(blend), "--engine", "preview", "--frames", "1-6", "--orbit", "90", "--out", str(film)]) == 0
    )
    assert addon.addon.bridge.movie_output.movie_frames(film) == (6, SIZE)
    capsys.readouterr()
    odd = ["--resolution", "47", "36"]
    assert main(["render", str(blend), "--engine", "preview", "--frames", "1-3", *odd, "--out", str(film)]) == 2
    assert "even width and height" in capsys.readouterr().err
    blocked = tmp_path / "file"
    blocked.write_text("a file where the folder would be")
    assert main(["render", str(blend), "--engine", "preview", "--frames", "1-3", "--out", str(blocked / "f.mp4")]) == 2
    assert "cannot be written" in capsys.readouterr().err


def test_a_farm_with_a_worker_killed_midway_renders_the_serial_frames(addon, saved_scene, tmp_path):
    import bpy

    blend, _vdb = saved_scene
    main = addon.cli.command_line.main
    animated = tmp_path / "orbit.blend"
    assert main(["animate", str(blend), "--frames", "1-8", "--orbit", "180", "--out", str(animated)]) == 0
    serial = tmp_path / "serial" / "f_####.exr"
    assert main(["render", str(animated), "--engine", "preview", "--frames", "1-8", "--out", str(serial)]) == 0

    dask_bake, farm, check = (
        addon.addon.bridge.dask_bake,
        addon.addon.bridge.render_farm,
        addon.addon.bridge.render_check,
    )
    bpy.ops.wm.open_mainfile(filepath=str(animated))
    frames = list(range(1, 9))
    targets = check.frame_targets(str(tmp_path / "farm" / "f_####.exr"), frames)
    targets[1].parent.mkdir()
    options = {"resolution": SIZE, "percentage": 100, "denoise": False, "legend": False, "scale": False}
    client, cluster = dask_bake.open_client(workers=2)
    killed = []

    def kill_one(result):
        if not killed:  # the worker that finished first dies with whatever it holds
            killed.append(result["pid"])
            os.kill(result["pid"], signal.SIGKILL)

    try:
        steps = farm.farm_frames(client, animated, "preview", 1, frames, targets, options, on_done=kill_one)
        paths, _seconds = addon.core.progress.run_steps(steps)
    finally:
        client.close()
        cluster.close()
    assert killed and sorted(paths) == frames
    for frame in frames:
        np.testing.assert_array_equal(
            _read(addon, paths[frame]), _read(addon, check.frame_path(str(serial), frame)), err_msg=f"frame {frame}"
        )
    # A rerun with Overwrite off: every frame is on disk, none is sent.
    before = {f: os.stat(p).st_mtime_ns for f, p in paths.items()}
    client, cluster = dask_bake.open_client(workers=1)
    try:
        steps = farm.farm_frames(client, animated, "preview", 1, frames, targets, {**options, "skip_existing": True})
        again, seconds = addon.core.progress.run_steps(steps)
    finally:
        client.close()
        cluster.close()
    assert seconds == {} and {f: os.stat(p).st_mtime_ns for f, p in again.items()} == before


def _movie(addon, folder):
    """Three steps of the blob, each 30 % brighter than the last, baked with ``--blend``."""
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (16, 14, 12)), indexing="ij")
    blob = np.exp(-(axes[0] ** 2 + 2 * axes[1] ** 2 + axes[2] ** 2) * 3).astype(np.float32)
    steps = folder / "steps"
    steps.mkdir()
    for k in range(3):
        np.save(steps / f"s_{k:03d}.npy", blob * (1 + 0.3 * k))
    blend = folder / "movie.blend"
    command = ["bake", str(steps / "s_000.npy"), "--out", str(folder / "movie"), "--voxel-size", "0.01"]
    assert addon.cli.command_line.main([*command, "--blend", str(blend), "--look", "none"]) == 0
    _edit(blend, _transparent_at_size)
    return blend


def test_a_movie_at_half_speed_holds_each_step_two_frames_in_every_engine(addon, gpu_info, tmp_path):
    """``animate --time-speed 0.5`` over frames 1-6 of a 3-step movie: the frames show steps
    0, 0, 1, 1, 2, 2; frame 4 in the VolViz engine, in Cycles (the same seed) and in EEVEE is
    frame 2 of the movie as baked, and not its frame 3."""
    import bpy

    main = addon.cli.command_line.main
    blend = _movie(addon, tmp_path)
    keyed = tmp_path / "slow.blend"
    assert main(["animate", str(blend), "--frames", "1-6", "--time-speed", "0.5", "--out", str(keyed)]) == 0

    def frames(path, shown):
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
        obj = volviz_volumes(scene)[0]
        images = {}
        for frame in shown:
            scene.frame_set(frame)
            images[frame] = (
                addon.addon.bridge.sequence_frames._sequence_number(obj, frame),
                addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3],
                addon.addon.bridge.render_check.render_engine(scene, "cycles", 16, seed=0)[..., :3],
                addon.addon.bridge.render_check.render_engine(scene, "eevee", 4)[..., :3],
            )
        return images

    slow = frames(keyed, range(1, 7))
    assert [slow[f][0] for f in range(1, 7)] == [1, 1, 2, 2, 3, 3]
    baked = frames(blend, (2, 3))
    for engine in (1, 2, 3):  # the VolViz engine, Cycles, EEVEE
        same = np.abs(slow[4][engine] - baked[2][engine]).mean()
        other = np.abs(slow[4][engine] - baked[3][engine]).mean()
        assert same < SAME_STEP_VS_OTHER_RATIO * other, (engine, same, other)
