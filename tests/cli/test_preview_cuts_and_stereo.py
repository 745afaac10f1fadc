"""`volviz preview --clip-plane` cuts where the plane equation says, and `--stereo` writes
each eye's own view side by side and as a red-cyan anaglyph."""

import json
import math

import numpy as np
import pytest

from tolerances import (
    CAMERA_ROUNDING_ABS,
    CLIP_PLANE_CUT_STEPS,
    CLIP_PLANE_KEPT_ALPHA_REL,
    CLIP_PLANE_MEDIAN_CUT_STEPS,
    STEREO_EYE_ABS,
)

VOXEL = 0.1
N = 16


def _last_json(done):
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def slab(volviz, tmp_path_factory):
    """A constant 16^3 block of 0.1 voxels (box -0.05 .. 1.55) and a TF of extinction 1/m."""
    folder = tmp_path_factory.mktemp("slab")
    np.save(folder / "c.npy", np.ones((N, N, N), np.float32))
    volviz("import-grid", folder / "c.npy", "--out", folder / "c.vdb", "--voxel-size", str(VOXEL))
    volviz("tf", "grey_ramp", "--range", "0", "1", "--max-extinction", "1", "--out", folder / "tf.json")
    return folder


def _down_z(*extra):
    # Orthographic straight down -z over the block, one pixel per voxel column (centres at i * 0.1).
    return ("--ortho", str(N * VOXEL), "--width", str(N), "--height", str(N), "--view", "0", "0", "1",
            "--up", "0,1,0", *extra)  # fmt: skip


def _exr(addon, path):
    return addon.addon.bridge.image_files.read_image(path)


def test_a_plane_across_the_rays_cuts_at_its_depth(addon, volviz, slab, tmp_path):
    cut = 0.6  # keep z >= 0.6: n = (0, 0, 1), d = -0.6
    report = _last_json(
        volviz(
            "preview",
            slab / "c.vdb",
            "--tf",
            slab / "tf.json",
            *_down_z("--clip-plane", f"0,0,1,{-cut}"),
            "--out",
            tmp_path / "cut.exr",
            "--json",
        )  # fmt: skip
    )
    assert report["inputs"]["clip_planes"] == [[0.0, 0.0, 1.0, -cut]]
    alpha = _exr(addon, tmp_path / "cut.exr")[..., 3]
    kept = -np.log(1.0 - alpha)  # sigma = 1/m at value 1: the length of medium each ray crossed
    top = (N - 0.5) * VOXEL
    step = VOXEL / 2.0  # two samples per voxel, the default
    np.testing.assert_allclose(top - kept, cut, atol=CLIP_PLANE_CUT_STEPS * step)
    assert abs(float(np.median(top - kept)) - cut) < CLIP_PLANE_MEDIAN_CUT_STEPS * step


def test_an_oblique_plane_keeps_the_side_its_equation_keeps(addon, volviz, slab, tmp_path):
    n, d = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0), -1.5 / math.sqrt(2.0)  # keep x + y >= 1.5
    plane = ",".join(f"{v:.9f}" for v in (*n, d))
    volviz("preview", slab / "c.vdb", "--tf", slab / "tf.json", *_down_z("--clip-plane", plane),
           "--out", tmp_path / "oblique.exr")  # fmt: skip
    alpha = _exr(addon, tmp_path / "oblique.exr")[..., 3]
    x = np.arange(N) * VOXEL  # pixel centres; rows from the top are y = (N - 1 - r) * VOXEL
    y = (N - 1 - np.arange(N)) * VOXEL
    side = (x[None, :] * n[0] + y[:, None] * n[1]) + d
    assert np.all(alpha[side < -0.01] == 0.0)
    full = 1.0 - math.exp(-N * VOXEL)
    np.testing.assert_allclose(alpha[side > 0.01], full, rtol=CLIP_PLANE_KEPT_ALPHA_REL)
    assert (side < -0.01).sum() > 50 and (side > 0.01).sum() > 50


def test_bad_clip_planes_and_stereo_separations_are_refused(volviz, slab, tmp_path):
    for args, message in (
        (("--clip-plane", "0,0,0,1"), "non-zero normal"),
        (("--clip-plane", "1,0,nan,1"), "finite"),
        (("--clip-plane", "1,0,0"), "NX,NY,NZ,D"),
        (("--stereo", "-0.1"), "separation"),
        (tuple(a for k in range(13) for a in ("--clip-plane", f"1,0,0,{-k}")), "at most 12"),
    ):
        done = volviz("preview", slab / "c.vdb", "--out", tmp_path / "x.png", *args, expect=2)
        assert message in done.stderr + done.stdout, args
        assert not (tmp_path / "x.png").exists()


def test_stereo_writes_each_eyes_view_side_by_side_and_as_an_anaglyph(addon, volviz, slab, tmp_path):
    data = np.zeros((N, N, N), np.float32)
    data[3:9, 4:12, 5:11] = 1.0
    data[9:14, 2:6, 2:14] = 0.5
    np.save(tmp_path / "b.npy", data)
    volviz("import-grid", tmp_path / "b.npy", "--out", tmp_path / "b.vdb", "--voxel-size", str(VOXEL))
    view = ("--width", "40", "--height", "30", "--tf", slab / "tf.json")
    separation = 0.3
    report = _last_json(
        volviz("preview", tmp_path / "b.vdb", *view, "--stereo", str(separation), "--out", tmp_path / "s.exr", "--json")
    )
    assert report["outputs"]["side_by_side"].endswith("s.exr")
    assert report["outputs"]["anaglyph"].endswith("s_anaglyph.exr")
    pair = _exr(addon, tmp_path / "s.exr")
    assert pair.shape == (30, 80, 4)
    c2w = np.array(report["camera"]["camera_to_world"])
    eyes = []
    for side in (-0.5, 0.5):
        shifted = c2w.copy()
        shifted[:3, 3] += side * separation * c2w[:3, 0]  # along the camera's own x axis
        camera = dict(report["camera"], camera_to_world=shifted.tolist())
        (tmp_path / "eye.json").write_text(json.dumps(camera))
        volviz("preview", tmp_path / "b.vdb", "--tf", slab / "tf.json", "--camera", tmp_path / "eye.json",
               "--out", tmp_path / f"eye{side}.exr")  # fmt: skip
        eyes.append(_exr(addon, tmp_path / f"eye{side}.exr"))
    np.testing.assert_allclose(pair[:, :40], eyes[0], atol=STEREO_EYE_ABS)
    np.testing.assert_allclose(pair[:, 40:], eyes[1], atol=STEREO_EYE_ABS)
    assert np.abs(eyes[0] - eyes[1]).max() > 0.05, "the eyes must see different views"
    anaglyph = _exr(addon, tmp_path / "s_anaglyph.exr")
    np.testing.assert_allclose(anaglyph[..., 0], eyes[0][..., 0], atol=STEREO_EYE_ABS)
    np.testing.assert_allclose(anaglyph[..., 1:3], eyes[1][..., 1:3], atol=STEREO_EYE_ABS)


@pytest.mark.gpu
def test_the_render_preview_operator_makes_a_stereo_pair_of_the_scene_camera(addon, scene, gpu_info, tmp_path):
    """Journey: a volume imported through the operator, a scene camera, Render Preview Frame
    with a stereo separation. Oracle: the mono frame with the camera object itself moved
    half the separation along its own x axis, each way."""
    import bpy
    from mathutils import Vector

    data = np.zeros((N, N, N), np.float32)
    data[3:9, 4:12, 5:11] = 1.0
    np.save(tmp_path / "b.npy", data)
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "b.npy"), frame_camera=True) == {"FINISHED"}
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 36, 24, 100
    camera = scene.camera
    assert bpy.ops.volviz.render_preview(stereo_separation=0.4) == {"FINISHED"}
    pair = _pixels(bpy.data.images["VolViz Preview"])
    anaglyph = _pixels(bpy.data.images["VolViz Preview Anaglyph"])
    assert pair.shape == (24, 72, 4)
    start = camera.matrix_world.copy()
    x_axis = Vector(start.col[0][:3]).normalized()
    mono = []
    for side in (-0.5, 0.5):
        camera.matrix_world = start
        camera.location = camera.location + side * 0.4 * x_axis
        bpy.context.view_layer.update()
        assert bpy.ops.volviz.render_preview() == {"FINISHED"}
        mono.append(_pixels(bpy.data.images["VolViz Preview"]))
    np.testing.assert_allclose(pair[:, :36], mono[0], atol=CAMERA_ROUNDING_ABS)
    np.testing.assert_allclose(pair[:, 36:], mono[1], atol=CAMERA_ROUNDING_ABS)
    assert np.abs(mono[0] - mono[1]).max() > 0.05
    np.testing.assert_allclose(anaglyph[..., 0], mono[0][..., 0], atol=CAMERA_ROUNDING_ABS)


def _pixels(image):
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(h, w, 4)[::-1]
