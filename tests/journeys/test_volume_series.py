"""Volume movies: series detection, a cached bake of an advected blob, the Blender Volume
sequence showing step k at frame k (scrubbing backwards too), and the bake command."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tolerances import (
    BAKED_SERIES_MAXIMA_ABS,
    FLOAT32_ROUNDING_ABS,
    FLOAT32_ROUNDING_REL,
    INTERPOLATED_VS_BAKED_STEP_ABS,
    PLAYBACK_PEAK_VOXELS,
)
from volviz.core.errors import VolVizError
from volviz.core.time_series import find_series, sequence_frame

ROOT = Path(__file__).resolve().parents[2]
STEPS = 6
N = 24


def blob_centre(k):
    """The analytic blob centre (voxel indices) at step k: advected along +x and +z."""
    return np.array([5.0 + 2.0 * k, 12.0, 8.0 + 1.0 * k])


def write_blob_series(folder: Path, steps=STEPS):
    folder.mkdir(parents=True, exist_ok=True)
    ijk = np.stack(np.meshgrid(*[np.arange(N)] * 3, indexing="ij"), axis=-1)
    for k in range(steps):
        blob = np.exp(-np.sum((ijk - blob_centre(k)) ** 2, axis=-1) / (2 * 2.0**2)).astype(np.float32)
        np.save(folder / f"blob_{k * 10:03d}.npy", blob)  # numbers 0, 10, 20...: sorted numerically
    return folder / "blob_000.npy"


def test_numbered_files_sort_by_number_and_patterns_match(tmp_path):
    for n in (9, 10, 100, 2):
        (tmp_path / f"snap_{n}.hdf5").write_bytes(b"")
    (tmp_path / "snap_x.hdf5").write_bytes(b"")
    (tmp_path / "other_3.hdf5").write_bytes(b"")
    for source in ("snap_9.hdf5", "snap_*.hdf5", "snap_#.hdf5"):
        series = find_series(tmp_path / source)
        assert [s.number for s in series.steps] == [2, 9, 10, 100]
    with pytest.raises(VolVizError, match="no files"):
        find_series(tmp_path / "none_*.vtu")


def test_pvd_collection_gives_files_and_times(tmp_path):
    for name in ("a.vtu", "b.vtu"):
        (tmp_path / name).write_text("")
    (tmp_path / "run.pvd").write_text(
        '<VTKFile type="Collection"><Collection>'
        '<DataSet timestep="0.5" file="b.vtu"/><DataSet timestep="0.25" file="a.vtu"/>'
        "</Collection></VTKFile>"
    )
    series = find_series(tmp_path / "run.pvd")
    assert [(s.path.name, s.time) for s in series.steps] == [("a.vtu", 0.25), ("b.vtu", 0.5)]
    (tmp_path / "bad.pvd").write_text('<VTKFile><Collection><DataSet file="gone.vtu"/></Collection></VTKFile>')
    with pytest.raises(VolVizError, match="file not found"):
        find_series(tmp_path / "bad.pvd")


def test_sequence_frame_modes():
    assert [sequence_frame(f, 10, 3) for f in (9, 10, 12, 13)] == [None, 1, 3, None]
    assert [sequence_frame(f, 10, 3, mode="EXTEND") for f in (5, 20)] == [1, 3]
    assert [sequence_frame(f, 1, 3, mode="REPEAT") for f in (1, 4, 5)] == [1, 1, 2]
    assert [sequence_frame(f, 1, 3, mode="PING_PONG") for f in range(1, 7)] == [1, 2, 3, 2, 1, 2]
    assert sequence_frame(10, 10, 3, frame_offset=4) == 5


def _peak(volume):
    return np.array(np.unravel_index(np.argmax(volume.data), volume.data.shape), float)


def test_bake_is_cached_and_the_sequence_shows_step_k_at_frame_k(addon, scene, tmp_path):
    import bpy

    series = addon.addon.bridge.import_series
    first = write_blob_series(tmp_path / "in")
    out = tmp_path / "baked"
    result = series.bake_series(first, out)
    assert result.converted == list(range(STEPS)) and [f.name for f in result.files][:2] == [
        "blob_0001.vdb",
        "blob_0002.vdb",
    ]
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    for k, path in enumerate(result.files):
        assert np.allclose(_peak(read_vdb(path)[0]), blob_centre(k))
    # A second bake converts nothing; a changed input converts only its step.
    again = series.bake_series(first, out)
    assert again.converted == [] and again.cached == list(range(STEPS))
    changed = np.load(tmp_path / "in" / "blob_030.npy") * 2
    np.save(tmp_path / "in" / "blob_030.npy", changed)
    third = series.bake_series(first, out)
    assert third.converted == [3]
    # The Volume sequence: step k at frame 5 + k, forwards and backwards.
    obj = series.make_volume_sequence(scene.collection, third, frame_start=5)
    file_at = addon.addon.bridge.sequence_frames.volume_file_at
    for k in list(range(STEPS)) + list(reversed(range(STEPS))):
        scene.frame_set(5 + k)
        path = file_at(obj)
        assert path.name == f"blob_{k + 1:04d}.vdb"
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
        assert Path(bpy.path.abspath(evaluated.data.grids.frame_filepath)).name == path.name
        assert np.allclose(_peak(read_vdb(path)[0]), blob_centre(k))
    scene.frame_set(5 + STEPS)
    assert file_at(obj) is None  # past the end (clipped)
    assert list(obj["volviz_times"]) == [0.0, 10.0, 20.0, 30.0, 40.0, 50.0]


def test_bake_command_writes_a_scene_that_renders_the_animation(tmp_path):
    first = write_blob_series(tmp_path / "in", steps=3)
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(tmp_path / "home"))

    def run(*args):
        done = subprocess.run(
            [str(ROOT / "volviz"), *map(str, args)], capture_output=True, text=True, env=env, timeout=600
        )
        assert done.returncode == 0, done.stderr[-3000:]
        return json.loads(done.stdout.strip().splitlines()[-1])

    out = run(
        "bake", first, "--out", tmp_path / "baked", "--blend", tmp_path / "movie.blend", "--frame-start", "1", "--json"
    )
    assert len(out["files"]) == 3 and out["converted"] == [0, 1, 2]
    # Render frames 1-3 with the preview engine: the blob moves along +x between frames.
    run(
        "render",
        tmp_path / "movie.blend",
        "--engine",
        "preview",
        "--frames",
        "1-3",
        "--out",
        tmp_path / "frames" / "f_####.exr",
        "--json",
    )
    names = sorted(p.name for p in (tmp_path / "frames").iterdir())
    assert names == ["f_0001.exr", "f_0002.exr", "f_0003.exr"]
    again = run("bake", first, "--out", tmp_path / "baked", "--json")
    assert again["converted"] == [] and again["cached"] == [0, 1, 2]


def test_import_series_operator_bakes_and_plays_the_sequence(addon, scene, tmp_path):
    # File > Import > Volume Series: the steps baked into the cache folder (cached like the
    # bake command; nothing beside the series), one Volume sequence from the start frame, the scene's range set;
    # a series that is not there is a clear error and makes nothing.
    import bpy

    first = write_blob_series(tmp_path / "in", steps=4)
    bpy.ops.volviz.import_series(filepath=str(first), frame_start=3)
    obj = bpy.context.view_layer.objects.active
    assert obj.data.is_sequence and (obj.data.frame_start, obj.data.frame_duration) == (3, 4)
    assert (scene.frame_start, scene.frame_end) == (3, 6)
    folder = Path(bpy.path.abspath(obj.data.filepath)).parent
    assert folder.name == "blob_vdb" and not (tmp_path / "in" / "blob_vdb").exists()
    assert sorted(p.name for p in folder.glob("*.vdb")) == [f"blob_{k:04d}.vdb" for k in range(1, 5)]
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    for k in (0, 3, 1):
        scene.frame_set(3 + k)
        np.testing.assert_allclose(
            _peak(read_vdb(addon.addon.bridge.sequence_frames.volume_file_at(obj))[0]), blob_centre(k)
        )
    names = set(bpy.data.objects.keys())
    with pytest.raises(RuntimeError, match="no files"):
        bpy.ops.volviz.import_series(filepath=str(tmp_path / "in" / "none_0001.npy"))
    assert set(bpy.data.objects.keys()) == names


def test_xdmf_time_series_is_one_step_per_time(addon, tmp_path):
    import meshio

    from fe_meshes import jittered_hexes

    points, hexes = jittered_hexes(n=3, jitter=0.2, seed=13)
    path = tmp_path / "flow.xdmf"
    cwd = os.getcwd()
    os.chdir(tmp_path)  # meshio writes the heavy data beside the .xdmf, relative to the working folder
    try:
        with meshio.xdmf.TimeSeriesWriter(path.name) as writer:
            writer.write_points_cells(points, [("hexahedron", hexes)])
            for t in (0.0, 0.25, 0.5):
                writer.write_data(t, point_data={"T": points[:, 0] + 10 * t})
    finally:
        os.chdir(cwd)
    _assert_one_step_per_time(addon, path, tmp_path)


def _assert_one_step_per_time(addon, path, tmp_path):
    """A file holding T = x + 10 t at t = 0, 0.25, 0.5: one series step and one baked
    VDB per time, the same voxels at every step."""
    series = find_series(path)
    assert [(s.part, s.time) for s in series.steps] == [(0, 0.0), (1, 0.25), (2, 0.5)]
    options = addon.core.bake_options.BakeOptions(fields=("T",), resolution=12, backend="cpu")
    result = addon.addon.bridge.import_series.bake_series(path, tmp_path / "baked", options=options)
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    maxima = [float(read_vdb(f)[0].data.max()) for f in result.files]
    assert result.times == [0.0, 0.25, 0.5]
    assert np.allclose(np.diff(maxima), 2.5, atol=BAKED_SERIES_MAXIMA_ABS)  # T = x + 10 t at the same voxels


def test_exodus_time_series_is_one_step_per_time(addon, tmp_path):
    from exodus_files import write_exodus

    from fe_meshes import jittered_hexes

    points, hexes = jittered_hexes(n=3, jitter=0.2, seed=13)
    path = tmp_path / "flow.e"
    times = [0.0, 0.25, 0.5]
    write_exodus(path, points, [("HEX8", hexes)], times, {"T": np.stack([points[:, 0] + 10 * t for t in times])})
    _assert_one_step_per_time(addon, path, tmp_path)


def _playing(addon, scene, tmp_path, monkeypatch, steps, stride=1):
    """A baked blob sequence from frame 1 with the prefetcher and the GPU cache cleared and
    decoding ahead on although headless (no window draws): (obj, result, prefetch, cache)."""
    series = addon.addon.bridge.import_series
    prefetch, cache = addon.addon.bridge.step_prefetch, addon.addon.bridge.preview_cache
    result = series.bake_series(write_blob_series(tmp_path / "in", steps=steps), tmp_path / "baked", stride=stride)
    obj = series.make_volume_sequence(scene.collection, result, frame_start=1)
    monkeypatch.setattr(prefetch, "PREFETCH_WITHOUT_WINDOW", True)
    prefetch.PREFETCHER.clear()
    cache.clear()
    return obj, result, prefetch, cache


def test_playback_decodes_the_next_steps_ahead_and_counts_stalls(addon, gpu_info, scene, tmp_path, monkeypatch):
    # The frame handler decodes the next steps (in the direction of playback) in a
    # background thread: stepping forwards or backwards through prefetched frames never
    # stalls the draw; a jump past what was prefetched is one stall; every step shown is
    # the analytic blob of its frame.
    import bpy

    obj, _result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=10)
    stats = prefetch.STATS

    def show(frame):
        scene.frame_set(frame)  # runs the frame-change handler: requests frames ahead
        prefetch.PREFETCHER.wait_all()
        resources = cache.resources_for(obj)
        np.testing.assert_allclose(_peak(resources.volume), blob_centre(frame - 1), atol=PLAYBACK_PEAK_VOXELS)

    scene.frame_set(1)
    prefetch.PREFETCHER.wait_all()
    frames, stalls = stats.frames, stats.stalls
    for frame in (2, 3):  # each was decoded while the previous one showed
        show(frame)
    assert (stats.frames - frames, stats.stalls - stalls) == (2, 0)
    show(10)  # a jump past what was decoded ahead: one stall
    assert stats.stalls - stalls == 1 and stats.wait_s > 0
    show(9)  # turning round: this frame was not ahead of the forward play
    assert stats.stalls - stalls == 2
    for frame in (8, 7):  # scrubbing back: the handler now decodes the frames before
        show(frame)
    assert stats.stalls - stalls == 2
    assert addon.addon.ui.frame_handler.on_frame_change in bpy.app.handlers.frame_change_post


def test_playback_uploads_the_next_step_between_frames(addon, gpu_info, scene, tmp_path, monkeypatch):
    # Double-buffered: once the next step (in the direction of playback) is decoded, the
    # main-thread timer's upload_ahead puts it on the GPU beside the shown one, so the
    # frame change only swaps textures (no stall, no upload); each step shown is the
    # analytic blob of its frame, forwards and after turning round.
    # With a texture budget of nothing, only the steps shown and the one ahead stay.
    obj, _result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=6)
    monkeypatch.setattr(cache, "STEP_TEXTURE_BUDGET", 0)
    stats = prefetch.STATS

    def show(frame):
        scene.frame_set(frame)
        resources = cache.resources_for(obj)
        np.testing.assert_allclose(_peak(resources.volume), blob_centre(frame - 1), atol=PLAYBACK_PEAK_VOXELS)
        prefetch.PREFETCHER.wait_all()

    def swapped_in_ahead(frame):
        assert cache.upload_ahead(obj) is True  # the next step, decoded: uploaded now
        assert cache.upload_ahead(obj) is False  # and only once
        ahead, stalls = stats.uploaded_ahead, stats.stalls
        show(frame)
        return stats.uploaded_ahead - ahead == 1 and stats.stalls == stalls

    show(1)
    show(2)  # playing forwards (the first frame change only tells where playback is)
    assert all(swapped_in_ahead(frame) for frame in (3, 4, 5))
    assert cache.upload_ahead(obj) is True  # step 6, ahead of frame 5 forwards
    ahead = stats.uploaded_ahead
    show(3)  # a jump back: not the step uploaded ahead (dropped), the prefetched one
    assert stats.uploaded_ahead == ahead
    assert swapped_in_ahead(2)  # now backwards: the step before is the one ahead


@pytest.mark.parametrize("budget, uploads", [(None, 0), (0, 6)])
def test_a_movie_within_the_texture_budget_replays_without_uploads(
    addon, gpu_info, scene, tmp_path, monkeypatch, budget, uploads
):
    # Steps shown stay on the GPU while they fit STEP_TEXTURE_BUDGET: after one pass over
    # a 6-step movie, a second pass uploads nothing (each frame only swaps textures) and
    # shows every step right; with no budget each step is uploaded again.
    obj, _result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=6)
    if budget is not None:
        monkeypatch.setattr(cache, "STEP_TEXTURE_BUDGET", budget)
    uploaded = []
    real_upload = cache._upload
    monkeypatch.setattr(cache, "_upload", lambda step, tf: uploaded.append(step) or real_upload(step, tf))
    for frame in range(1, 7):
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        cache.resources_for(obj)
    assert len(uploaded) == 6
    uploaded.clear()
    for frame in range(1, 7):
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        resources = cache.resources_for(obj)
        np.testing.assert_allclose(_peak(resources.volume), blob_centre(frame - 1), atol=PLAYBACK_PEAK_VOXELS)
    assert len(uploaded) == uploads


def test_playback_decodes_ahead_across_the_loop_of_the_scene_range(addon, gpu_info, scene, tmp_path, monkeypatch):
    # Blender's playback loops over the scene's frame range: at its end the frames
    # decoded ahead are its first ones (backwards, its last), never past the range.
    obj, result, prefetch, _cache = _playing(addon, scene, tmp_path, monkeypatch, steps=6)
    assert [prefetch.frame_after(6, k, (1, 6)) for k in (1, 2, -6, 0)] == [1, 2, 6, 6]
    assert [prefetch.frame_after(1, -k, (1, 6)) for k in (1, 2)] == [6, 5]
    assert prefetch.frame_after(9, 1, (1, 6)) == 10  # outside the range: no loop
    # From the range's end to its start is playback looping on, not a turn.
    assert [prefetch.direction_of(a, b, (1, 6)) for a, b in ((6, 1), (1, 6), (3, 2), (2, 3), (6, 2))] == [
        1,
        -1,
        -1,
        1,
        -1,
    ]
    scene.frame_start, scene.frame_end = 1, 6
    scene.frame_set(5)
    scene.frame_set(6)  # forwards, at the end of the range
    names = [Path(p).name for p, _ in prefetch.upcoming_keys(obj, 6, 1, (1, 6))]
    assert names == ["blob_0001.vdb", "blob_0002.vdb", "blob_0003.vdb"]
    prefetch.PREFETCHER.wait_all()
    assert prefetch.PREFETCHER.ready((str(result.files[0]), obj.volviz.field_name))
    names = [Path(p).name for p, _ in prefetch.upcoming_keys(obj, 1, -1, (1, 6))]
    assert names == ["blob_0006.vdb", "blob_0005.vdb", "blob_0004.vdb"]


@pytest.mark.parametrize("budget, stalls", [(1, 1), (None, 0)])
def test_decoded_steps_stay_in_memory_up_to_the_budget(addon, gpu_info, scene, tmp_path, monkeypatch, budget, stalls):
    # Steps seen stay decoded while they fit MEMORY_BUDGET (at least MIN_KEEP of them):
    # after playing 1..10, a jump back to frame 1 is a stall only when the budget held
    # too little to keep it (the GPU keeping no more than it must, so it is not there).
    obj, _result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=10)
    monkeypatch.setattr(cache, "STEP_TEXTURE_BUDGET", 0)
    if budget is not None:
        monkeypatch.setattr(prefetch, "MEMORY_BUDGET", budget)
    assert prefetch.MIN_KEEP < 10
    for frame in range(1, 11):
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        cache.resources_for(obj)
    before = prefetch.STATS.stalls
    scene.frame_set(1)
    resources = cache.resources_for(obj)
    np.testing.assert_allclose(_peak(resources.volume), blob_centre(0), atol=PLAYBACK_PEAK_VOXELS)
    assert prefetch.STATS.stalls - before == stalls


def test_a_rebake_rewrites_no_in_between_frame_and_a_new_stride_reconverts(addon, scene, tmp_path):
    # The cache covers the interpolated frames too: the same bake again writes nothing.
    # With another stride the step files move (step k at frame k * stride + 1); an old
    # in-between file now at a step's name must not be taken for that step.
    series = addon.addon.bridge.import_series
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    first = write_blob_series(tmp_path / "in", steps=3)
    out = tmp_path / "slow"
    series.bake_series(first, out, stride=3)
    stamps = {f.name: f.stat().st_mtime_ns for f in out.glob("*.vdb")}
    again = series.bake_series(first, out, stride=3)
    assert again.converted == [] and {f.name: f.stat().st_mtime_ns for f in out.glob("*.vdb")} == stamps
    two = series.bake_series(first, out, stride=2)
    assert two.converted == [1, 2]  # step 0 stays blob_0001.vdb; blob_0003.vdb was an in-between frame
    for k in range(3):
        np.testing.assert_allclose(_peak(read_vdb(two.files[2 * k])[0]), blob_centre(k))


def test_slow_motion_frames_blend_their_two_steps_on_the_gpu(addon, gpu_info, scene, tmp_path, monkeypatch):
    # With a stride, the preview blends the two baked steps around an in-between frame on
    # the GPU; playing through decodes only the steps' own files, and each in-between image
    # equals the one of the baked in-between file (float rounding), ray-marched and sliced.
    import math

    from volviz.core import camera
    from volviz.core.slice_settings import SliceSettings

    raymarch, slices = addon.gpu_shaders.raymarch, addon.gpu_shaders.slices
    obj, result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=3, stride=3)
    assert obj["volviz_stride"] == 3 and obj.volviz.interpolate_steps
    from volviz.core import transfer_function as tfm

    cool_warm = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (1.0, 1.0)), 4.0)
    addon.addon.bridge.tf_settings.apply_transfer_function(obj.volviz, cool_warm)  # colour varies: slices show it
    first = addon.addon.bridge.vdb_read.read_vdb(result.files[0])[0]
    cam = camera.frame_points(first.world_corners(), 40, 40, fov_x=math.radians(40))
    cut = SliceSettings(planes=((2, 0.4),), opacity=1.0)

    def images():
        items = addon.addon.ui.viewport_draw.draw_items([obj], interactive=False)
        resources = items[0][0]
        return resources, raymarch.render_items(items, cam), slices.render_slices(resources, cam, cut)

    decoded = set()
    for frame in range(1, 8):  # playing through: only the steps' own files are decoded
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        images()
        decoded |= {Path(p).name for p, _ in prefetch.PREFETCHER._futures}
    assert decoded == {"blob_0001.vdb", "blob_0004.vdb", "blob_0007.vdb"}
    for frame in (2, 3, 5, 6):
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        resources, blended, cut_blended = images()
        assert resources.next_tex is not None and resources.blend == pytest.approx(((frame - 1) % 3) / 3)
        obj.volviz.interpolate_steps = False  # the baked in-between file instead
        baked, image, cut_image = images()
        obj.volviz.interpolate_steps = True
        assert baked.next_tex is None and image[..., 3].max() > 0.05
        assert np.abs(blended - image).max() < INTERPOLATED_VS_BAKED_STEP_ABS
        assert np.abs(cut_blended - cut_image).max() < INTERPOLATED_VS_BAKED_STEP_ABS and cut_image[..., 3].max() > 0


def test_a_stride_bakes_interpolated_frames_between_steps(addon, scene, tmp_path):
    # Slow motion: 3 frames per step; the frames between steps k and k + 1 are
    # (1 - w) A + w B (w = 1/3, 2/3) of the baked steps, exactly (float32 rounding); the
    # steps themselves stay where they were baked, and the sequence plays every frame.
    series = addon.addon.bridge.import_series
    read = addon.addon.bridge.vdb_read.read_vdb
    first = write_blob_series(tmp_path / "in", steps=3)
    result = series.bake_series(first, tmp_path / "slow", stride=3)
    assert [f.name for f in result.files] == [f"blob_{n:04d}.vdb" for n in range(1, 8)]
    a, b = read(result.files[0])[0].data, read(result.files[3])[0].data
    for j, w in ((1, 1 / 3), (2, 2 / 3)):
        np.testing.assert_allclose(read(result.files[j])[0].data, (1 - w) * a + w * b, atol=FLOAT32_ROUNDING_ABS)
    np.testing.assert_allclose(_peak(read(result.files[6])[0]), blob_centre(2), atol=PLAYBACK_PEAK_VOXELS)
    np.testing.assert_allclose(result.times[1], result.times[0] + (result.times[3] - result.times[0]) / 3)
    obj = series.make_volume_sequence(scene.collection, result, frame_start=1)
    assert obj.data.frame_duration == 7
    with pytest.raises(addon.core.errors.VolVizError, match="stride"):
        series.bake_series(first, tmp_path / "bad", stride=0)


def _write_4d_nifti(path, steps=3):
    """A 4D NIfTI (2 mm voxels) whose step k holds the blob at blob_centre(k)."""
    import nibabel

    ijk = np.stack(np.meshgrid(*[np.arange(N)] * 3, indexing="ij"), axis=-1)
    frames = [np.exp(-np.sum((ijk - blob_centre(k)) ** 2, axis=-1) / (2 * 2.0**2)) for k in range(steps)]
    image = nibabel.Nifti1Image(np.stack(frames, axis=-1).astype(np.float32), np.diag([2.0, 2.0, 2.0, 1.0]))
    image.header.set_xyzt_units("mm", "sec")
    nibabel.save(image, path)
    return path


def test_a_4d_nifti_imports_as_a_volume_sequence_of_its_time_steps(addon, scene, tmp_path):
    """File > Import > Volume Series on one 4D file: one step per volume along its fourth
    axis, step k at frame start + k, placed by the file's affine (2 mm voxels, in metres,
    magnified 10x as every voxel under 1 cm is: Cycles' placement, docs/conventions.md)."""
    import bpy

    path = _write_4d_nifti(tmp_path / "fmri.nii", steps=3)
    assert [s.part for s in find_series(path)] == [0, 1, 2]
    assert bpy.ops.volviz.import_series(filepath=str(path), frame_start=1) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    assert obj.data.is_sequence and obj.data.frame_duration == 3
    read_vdb = addon.addon.bridge.vdb_read.read_vdb
    for k in (2, 0, 1):
        scene.frame_set(1 + k)
        volume = read_vdb(addon.addon.bridge.sequence_frames.volume_file_at(obj))[0]
        assert volume.magnification == 10.0
        np.testing.assert_allclose(volume.voxel_size, (0.02,) * 3, rtol=FLOAT32_ROUNDING_REL)
        np.testing.assert_allclose(_peak(volume), blob_centre(k))  # its voxel index


def test_bake_command_on_a_4d_file_places_it_and_refuses_ignored_options(tmp_path, volviz):
    path = _write_4d_nifti(tmp_path / "fmri.nii", steps=2)
    info = volviz("info", path)
    assert "time step 0 of 2" in info.stdout
    second = json.loads(volviz("info", path, "--time-step", "1", "--json").stdout.strip().splitlines()[-1])
    assert second["grids"][0]["time_step"] == 1 and second["grids"][0]["time_steps"] == 2
    out = json.loads(
        volviz("bake", path, "--out", tmp_path / "baked", "--voxel-size", "0.01", "--json").stdout.splitlines()[-1]
    )
    assert len(out["files"]) == 2
    placed = json.loads(volviz("info", out["files"][1], "--json").stdout.strip().splitlines()[-1])["grids"][0]
    np.testing.assert_allclose(
        placed["voxel_size"], (0.01,) * 3, rtol=FLOAT32_ROUNDING_REL
    )  # the voxel size given, not 2 mm
    refused = volviz("bake", path, "--out", tmp_path / "other", "--resolution", "64", expect=2)
    assert "--resolution would be ignored for a grid series" in refused.stderr
    assert not (tmp_path / "other").exists()
