"""Legends: the colour bar's pixels are the TF's colours at their values, its ticks sit
where the TF's normalisation puts them (linear and log), the scale bar is as long as it
says; the same legend is laid over `volviz preview` images, `volviz render` frames and the
frames a Render Animation writes."""

import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tolerances import (
    FLOAT32_ROUNDING_ABS,
    FLOAT64_ROUNDING_REL,
    LEGEND_BAR_ABS,
    LEGEND_DRAW_ABS,
    LEGEND_LABEL_REL,
    LEGEND_PNG_ABS,
    LEGEND_TICK_COLOR_ABS,
    LEGEND_TICK_ROW_PX,
)
from volviz.core import legend
from volviz.core import transfer_function as tfm
from volviz.core.camera import Camera, look_at
from volviz.core.color_space import linear_to_srgb


def _u_linear(v, vmin, vmax):
    return (v - vmin) / (vmax - vmin)


def _u_log(v, vmin, vmax):
    return (math.log10(v) - math.log10(vmin)) / (math.log10(vmax) - math.log10(vmin))


CASES = {
    "linear": (tfm.preset("viridis", (-3.0, 7.0), 1.0), _u_linear),
    "log": (tfm.preset("inferno", (2e-4, 3e5), 1.0, log_scale=True), _u_log),
    "diverging": (tfm.preset("rdbu_r", (-1.0, 1.0), 1.0), _u_linear),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_bar_shows_the_tf_and_the_ticks_sit_at_their_values(case):
    tf, u_of = CASES[case]
    bar = legend.color_bar(tf, "density (kg/m^3)", length=220)
    x0, top, x1, bottom = bar.bar
    length = bottom - top
    rows = bar.rgba[top:bottom, (x0 + x1) // 2, :3]
    u_rows = 1.0 - (np.arange(length) + 0.5) / length
    np.testing.assert_allclose(rows, linear_to_srgb(tf.color_at(u_rows)), atol=LEGEND_BAR_ABS)
    assert np.all(bar.rgba[top:bottom, x0:x1, 3] == 1.0)
    vmin, vmax = tf.value_range
    assert len(bar.ticks) >= 3
    for value, label, y in bar.ticks:
        assert vmin <= value <= vmax
        u = u_of(value, vmin, vmax)
        assert y == pytest.approx(top + (1.0 - u) * length, abs=LEGEND_TICK_ROW_PX)
        row = min(int(y), bottom - 1)
        np.testing.assert_allclose(bar.rgba[row, x0, :3], linear_to_srgb(tf.color_at(u)), atol=LEGEND_TICK_COLOR_ABS)
        assert float(label) == pytest.approx(value, rel=LEGEND_LABEL_REL)


def test_ticks_are_round_numbers():
    assert legend.linear_ticks(0.0, 2.5) == (0.0, 0.5, 1.0, 1.5, 2.0, 2.5)
    assert legend.linear_ticks(-1000.0, 2000.0, target=4) == (-1000.0, 0.0, 1000.0, 2000.0)
    assert legend.linear_ticks(1234.0, 13000.0) == (2000.0, 4000.0, 6000.0, 8000.0, 10000.0, 12000.0)
    assert legend.log_ticks(1e-3, 1e4, target=4) == (1e-2, 1.0, 1e2, 1e4)
    assert legend.log_ticks(2.0, 90.0) == (2.0, 5.0, 10.0, 20.0, 50.0)
    ticks = legend.log_ticks(1e-30, 1e30)
    assert 3 <= len(ticks) <= 8 and all(math.log10(t) == round(math.log10(t)) for t in ticks)


@pytest.mark.parametrize("ortho", [True, False])
def test_the_scale_bar_is_as_long_as_its_label(ortho):
    c2w = look_at((0.0, -5.0, 0.0), (0.0, 0.0, 0.0), up=(0, 0, 1))
    if ortho:
        cam = Camera.orthographic(c2w, 400, 300, 2.0)
        expected = 2.0 / 400
    else:
        cam = Camera.perspective(c2w, 400, 300, math.radians(40))
        expected = 2.0 * 5.0 * math.tan(math.radians(20)) / 400  # at the target's distance
    units = legend.world_per_pixel(cam, legend.view_depth(c2w, (0.0, 0.0, 0.0)))
    assert units == pytest.approx(expected, rel=FLOAT64_ROUNDING_REL)
    bar = legend.scale_bar(units, "m")
    length, label, px = bar.ticks[0]
    assert px * units == pytest.approx(length, rel=FLOAT64_ROUNDING_REL)
    mantissa = length / 10 ** math.floor(math.log10(length))
    assert round(mantissa, 9) in (1.0, 2.0, 5.0) and 120 / 2.5 <= px <= 120
    x0, _, x1, _ = bar.bar
    assert abs((x1 - x0) - px) <= 0.5 and label.endswith(" m")
    assert float(label.split()[0]) == pytest.approx(length)


@pytest.mark.parametrize(
    ("length", "label"),
    [(5e-7, "500 nm"), (2e-6, "2 um"), (1e-3, "1 mm"), (5e-3, "5 mm"), (0.05, "0.05 m"), (2.0, "2 m")],
)
def test_a_scale_bar_under_a_centimetre_says_its_length_with_an_si_prefix(length, label):
    # A bar for a microscope's or cryo-EM map's pixels: 120 px at length / 100 a pixel are
    # one 1-2-5 length, labelled with the prefix that makes it 1..999.
    bar = legend.scale_bar(length / 100)
    assert bar.ticks[0][0] == pytest.approx(length, rel=FLOAT64_ROUNDING_REL) and bar.ticks[0][1] == label


def test_compositing_shows_the_legends_own_colours_in_srgb():
    tf = tfm.preset("turbo", (0.0, 1.0), 1.0)
    bar = legend.color_bar(tf, "t")
    frame = np.zeros((300, 400, 4), np.float32)
    out = legend.composite_linear(frame, bar, "bottom_left", margin=5)
    x, y = legend.placement((400, 300), bar.size, "bottom_left", 5)
    x0, top, x1, bottom = bar.bar
    np.testing.assert_allclose(
        linear_to_srgb(out[y + top : y + bottom, x + x0, :3]), bar.rgba[top:bottom, x0, :3], atol=FLOAT32_ROUNDING_ABS
    )


def test_bad_legend_requests_are_errors():
    from volviz.core.errors import VolVizError

    with pytest.raises(VolVizError, match="unknown corner"):
        legend.placement((10, 10), (2, 2), "middle")
    with pytest.raises(VolVizError, match="world size per pixel"):
        legend.scale_bar(float("nan"))


def _png(path):
    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64) / 255.0


def _bar_in(png, placed):
    """The middle column of a placed colour bar ((Legend, (x, y)), a LegendLayout's) in an image."""
    bar, (x, y) = placed
    x0, top, x1, bottom = bar.bar
    return png[y + top : y + bottom, x + (x0 + x1) // 2]


def test_volviz_preview_lays_the_colour_bar_over_its_png(volviz, tmp_path):
    data = np.linspace(0.0, 4.0, 16**3).reshape(16, 16, 16).astype(np.float32) + 0.5
    np.save(tmp_path / "g.npy", data)
    volviz("import-grid", tmp_path / "g.npy", "--out", tmp_path / "g.vdb", "--voxel-size", "0.1")
    volviz("tf", "magma", "--range", "0.5", "4.5", "--out", tmp_path / "tf.json")
    volviz(
        "preview", tmp_path / "g.vdb", "--tf", tmp_path / "tf.json", "--width", "320", "--height", "300",
        "--legend", "--legend-corner", "top_left", "--scale-bar", "--out", tmp_path / "p.png",
    )  # fmt: skip
    tf = tfm.TransferFunction.from_json(tmp_path / "tf.json")
    # Laid out to fit the 320 x 300 image beside a scale bar (whose length, any here, does
    # not move the colour bar).
    placed = legend.lay_out((320, 300), [legend.ColorBarSpec(tf, "density")], 1e-3, "top_left").placed[0]
    column = _bar_in(_png(tmp_path / "p.png"), placed)
    u = 1.0 - (np.arange(len(column)) + 0.5) / len(column)
    np.testing.assert_allclose(column, linear_to_srgb(tf.color_at(u)), atol=LEGEND_PNG_ABS)


@pytest.mark.gpu
def test_render_animation_and_volviz_render_carry_the_legend(addon, scene, gpu_info, tmp_path, volviz):
    import bpy

    np.save(tmp_path / "g.npy", np.linspace(0.0, 2.0, 12**3).reshape(12, 12, 12))
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy")) == {"FINISHED"}
    obj = bpy.context.active_object
    obj.volviz.preset = "plasma"
    scene = bpy.context.scene
    scene.render.engine = "VOLVIZ"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 260, 280, 100
    settings = scene.volviz_legend
    settings.show_color_bar, settings.in_renders, settings.corner = True, True, "bottom_right"
    scene.frame_start = scene.frame_end = 1
    scene.render.filepath = str(tmp_path / "anim" / "f_####")
    scene.render.image_settings.file_format = "PNG"
    assert bpy.ops.render.render(animation=True) == {"FINISHED"}
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    camera = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)
    # The scene's length, width and title, fitted to its 260 x 280 frame.
    (placed,) = addon.addon.bridge.legends.legends_for(scene, camera, obj, color_bar=True, scale=False)
    bar = placed[0]
    u = 1.0 - (np.arange(bar.bar[3] - bar.bar[1]) + 0.5) / (bar.bar[3] - bar.bar[1])
    expected = linear_to_srgb(tf.color_at(u))
    np.testing.assert_allclose(_bar_in(_png(tmp_path / "anim" / "f_0001.png"), placed), expected, atol=LEGEND_PNG_ABS)
    settings.in_renders = False
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "s.blend"))
    volviz("render", tmp_path / "s.blend", "--engine", "preview", "--legend", "--out", tmp_path / "r.png")
    np.testing.assert_allclose(_bar_in(_png(tmp_path / "r.png"), placed), expected, atol=LEGEND_PNG_ABS)


@pytest.mark.gpu
def test_the_viewport_handler_draws_the_legend_image(addon, gpu_info):
    """What the POST_PIXEL handler draws (its texture and quad, into an offscreen buffer in
    pixel coordinates, as the region's are) is the legend's own image."""
    import gpu
    from mathutils import Matrix

    overlay = addon.addon.ui.legend_overlay
    bar = legend.color_bar(tfm.preset("cividis", (0.0, 3.0), 1.0), "pressure (Pa)")
    w, h = bar.size
    offscreen = gpu.types.GPUOffScreen(w, h, format="RGBA32F")
    with offscreen.bind():
        framebuffer = gpu.state.active_framebuffer_get()
        framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
        with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
            gpu.matrix.load_identity()
            to_ndc = Matrix(((2.0 / w, 0, 0, -1.0), (0, 2.0 / h, 0, -1.0), (0, 0, 1, 0), (0, 0, 0, 1)))
            gpu.matrix.load_projection_matrix(to_ndc)
            texture, _, _ = overlay._texture(("test", bar.ticks), bar)
            overlay._draw_image(texture, 0, 0, w, h)
        drawn = np.array(framebuffer.read_color(0, 0, w, h, 4, 0, "FLOAT").to_list(), dtype=np.float64)
    offscreen.free()
    drawn = drawn.reshape(h, w, 4)[::-1]  # rows from the top
    x0, top, x1, bottom = bar.bar
    # Over a clear buffer, alpha blending leaves colour * alpha: the bar (alpha 1) exactly.
    np.testing.assert_allclose(drawn[top:bottom, x0:x1, :3], bar.rgba[top:bottom, x0:x1, :3], atol=LEGEND_DRAW_ABS)


def test_a_real_mri_gets_its_legend_in_a_preview_png(volviz, tmp_path):
    """nibabel's own anatomical.nii, imported and previewed from the command line with
    --legend: the bar in the PNG shows the TF the preview used (its --json report's) at
    every row, titled with the field's name."""
    import json

    import nibabel.testing

    mri = Path(nibabel.testing.data_path) / "anatomical.nii"
    volviz("import-grid", mri, "--out", tmp_path / "mri.vdb")
    done = volviz(
        "preview", tmp_path / "mri.vdb", "--mode", "mip", "--preset", "viridis", "--legend",
        "--width", "300", "--height", "280", "--out", tmp_path / "mri.png", "--json",
    )  # fmt: skip
    report = json.loads(done.stdout.strip().splitlines()[-1])
    tf = tfm.TransferFunction.from_dict(report["transfer_function"])
    title = report["grids"][0]["name"]
    assert title == "anatomical"
    placed = legend.lay_out((300, 280), [legend.ColorBarSpec(tf, title)]).placed[0]  # fitted to the image
    column = _bar_in(_png(tmp_path / "mri.png"), placed)
    u = 1.0 - (np.arange(len(column)) + 0.5) / len(column)
    np.testing.assert_allclose(column, linear_to_srgb(tf.color_at(u)), atol=LEGEND_PNG_ABS)


@pytest.mark.gpu
def test_preview_and_render_scale_bars_say_the_same_micrometres(addon, scene, gpu_info, tmp_path, volviz):
    """A microscope's stack in micrometres (0.5 um voxels, placed magnified x10^5 so that
    OpenVDB and Cycles hold it): ``volviz preview --scale-bar`` labels its scale bar in the file's
    lengths, as a render of the same volume through the same camera does (``render
    --scale-bar``'s ``frame_with_legends``): 80 um across 320 px give a 20 um bar, not
    "2 m" (the magnified world length). The preview's PNG is its plain PNG with the
    render path's scale bar laid over it, pixel for pixel."""
    import json

    import bpy
    import tifffile

    z, y, x = np.meshgrid(np.arange(8), np.arange(20), np.arange(24), indexing="ij")
    cells = np.exp(-((x - 12.0) ** 2 + (y - 10.0) ** 2) / 30.0).astype(np.float32)
    tif = tmp_path / "cells.ome.tif"
    tifffile.imwrite(tif, cells, metadata={"axes": "ZYX", "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5,
                                           "PhysicalSizeZ": 0.5})  # fmt: skip
    volviz("import-grid", tif, "--out", tmp_path / "cells.vdb")
    view = ["preview", tmp_path / "cells.vdb", "--ortho", "8", "--width", "320", "--height", "240", "--json"]
    report = json.loads(volviz(*view, "--out", tmp_path / "plain.png").stdout.strip().splitlines()[-1])
    volviz(*view, "--scale-bar", "--out", tmp_path / "bar.png")

    # The same file imported in Blender, framed by the preview's camera, its frame's legends.
    assert bpy.ops.volviz.import_tiff(filepath=str(tif), frame_camera=False) == {"FINISHED"}
    assert bpy.context.active_object.volviz.magnification == 1e5
    cam = addon.core.camera.Camera(
        np.array(report["camera"]["camera_to_world"]), np.array(report["camera"]["projection"]), 320, 240
    )
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    overlay = addon.addon.bridge.legends
    ((bar, _),) = overlay.legends_for(scene, cam, None, color_bar=False, scale=True)
    assert bar.ticks[0][1] == "20 um"
    plain = _png(tmp_path / "plain.png")
    rendered = addon.addon.bridge.render_check.frame_with_legends(scene, _linear_of(plain), scale=True)
    addon.addon.bridge.image_files.save_image(tmp_path / "expected.png", rendered)
    expected, previewed = _png(tmp_path / "expected.png"), _png(tmp_path / "bar.png")
    drawn = np.any(expected != plain, axis=2) | np.any(previewed != plain, axis=2)
    assert drawn.any()
    np.testing.assert_allclose(previewed[drawn], expected[drawn], atol=LEGEND_PNG_ABS)


def _linear_of(srgb_rgb: np.ndarray) -> np.ndarray:
    """(h, w, 4) linear float32, opaque, of an sRGB PNG's (h, w, 3) values."""
    from volviz.core.color_space import srgb_to_linear

    out = np.ones((*srgb_rgb.shape[:2], 4), np.float32)
    out[..., :3] = srgb_to_linear(srgb_rgb)
    return out


def _changed_box(frame, out):
    """(x0, y0, x1, y1) of the pixels where ``out`` differs from ``frame``."""
    rows, cols = np.nonzero(np.any(out != frame, axis=2))
    return int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1


def _text_pixels(item, colour_bar: bool):
    """(rows, cols) of a legend's text (labels, title, a scale bar's bar: what is brighter than
    its box), drawn over a plain background (and the legend so drawn); a colour bar's own
    colours left out."""
    w, h = item.size
    canvas = legend.composite_linear(np.full((h, w, 4), 0.5, np.float32), item, "top_left", margin=0)
    text = canvas[..., 0] > canvas[0, 0, 0]  # the corner pixel is the box's own colour
    if colour_bar:
        x0, top, x1, bottom = item.bar
        text[top:bottom, x0:x1] = False
    return np.nonzero(text), canvas


@pytest.mark.parametrize("corner", legend.CORNERS)
@pytest.mark.parametrize("size", [(320, 240), (160, 120), (1920, 1080)])
def test_the_legends_fit_the_image(addon, volume_obj, size, corner):
    """The colour bar and the scale bar laid over a frame (``legends_for`` and
    ``composite_into``: the viewport's, the renders' and ``volviz preview``'s), at a small
    image size as at a large one: each lies wholly in the frame, every text pixel of its tick
    labels and title (found in the legend drawn over a plain background) shown in the frame
    unchanged, and the two do not overlap."""
    import bpy

    overlay = addon.addon.bridge.legends
    scene = bpy.context.scene
    scene.volviz_legend.corner, scene.volviz_legend.title = corner, "density (kg/m^3)"
    w, h = size
    centre = addon.addon.bridge.volume_object.box_corners(volume_obj).mean(axis=0)
    cam = Camera.perspective(look_at(centre + (0.0, -6.0, 1.0), centre, up=(0, 0, 1)), w, h, math.radians(40))
    legends = list(overlay.legends_for(scene, cam, volume_obj, color_bar=True, scale=True))
    assert len(legends) == 2
    frame = np.full((h, w, 4), 0.5, np.float32)
    full = overlay.composite_into(frame, legends)
    boxes = []
    for n, entry in enumerate(legends):  # the colour bar, then the scale bar
        item = entry[0]
        x0, y0, x1, y1 = _changed_box(frame, overlay.composite_into(frame, [entry]))
        boxes.append((x0, y0, x1, y1))
        (rows, cols), canvas = _text_pixels(item, colour_bar=n == 0)
        fr, fc = rows + y0, cols + x0
        inside = (fr < h) & (fc < w)
        if n == 0:
            ys = [y for _, _, y in item.ticks]
            half = np.abs(np.diff(ys)).min() / 2.0 if len(ys) > 1 else float(h)
            for _value, label, y in item.ticks:
                band = np.abs(rows + 0.5 - y) < half
                assert band.any() and inside[band].all(), f"the label {label!r} runs out of the {w}x{h} frame"
        assert inside.all(), f"text of the legend runs out of the {w}x{h} frame"
        shown = full[fr, fc, :3]
        np.testing.assert_array_equal(shown, canvas[rows, cols, :3], err_msg="text drawn over")
        assert (x1 - x0, y1 - y0) == item.size, f"the legend ({item.size}) is cut to {(x1 - x0, y1 - y0)}"
    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes
    assert ax1 <= bx0 or bx1 <= ax0 or ay1 <= by0 or by1 <= ay0, f"the bars overlap: {boxes}"


def test_the_colour_bar_grows_with_the_image(addon, volume_obj):
    """The Legend panel's length and font size are those of a 512-pixel-high image (the
    preview's default); a taller image scales them with its height, a small one down to the
    floors (text still readable), whatever room there is."""
    import bpy

    overlay = addon.addon.bridge.legends
    scene = bpy.context.scene
    settings = scene.volviz_legend
    c2w = look_at((0.0, -6.0, 1.0), (0.0, 0.0, 0.0), up=(0, 0, 1))

    def bar_at(height):
        cam = Camera.perspective(c2w, height * 4 // 3, height, math.radians(40))
        ((bar, _),) = overlay.legends_for(scene, cam, volume_obj, color_bar=True, scale=False)
        return bar

    tall = bar_at(1080)
    assert tall.bar[3] - tall.bar[1] == round(settings.length * 1080 / 512)
    assert tall.font_size == round(settings.font_size * 1080 / 512)
    usual = bar_at(512)
    assert legend.REFERENCE_HEIGHT == 512
    assert (usual.bar[3] - usual.bar[1], usual.font_size) == (settings.length, settings.font_size)
    small = bar_at(120)
    assert small.bar[3] - small.bar[1] >= legend.LENGTH_FLOOR and small.font_size >= legend.FONT_FLOOR


def test_where_nothing_else_fits_the_scale_bar_is_left_out_with_a_note():
    """Two channels' colour bars and a scale bar in a 160 x 120 image: at the least text and
    bar length the three do not fit one column, so the scale bar is left out (last), said in
    the layout's notes for the caller to report; the bars left lie in the frame, apart."""
    bars = [legend.ColorBarSpec(tfm.preset("viridis", (0.0, 5.0), 1.0), "DAPI"),
            legend.ColorBarSpec(tfm.preset("magma", (0.0, 2500.0), 1.0), "GFP")]  # fmt: skip
    layout = legend.lay_out((160, 120), bars, 2.5e-7, "top_left", length=220)
    assert [item.title for item, _ in layout] == ["DAPI", "GFP"]
    assert layout.notes == ("the scale bar is left out: a 160 x 120 image has no room for it",)
    (a, (ax, ay)), (b, (bx, by)) = layout.placed
    assert ay + a.size[1] <= by and by + b.size[1] <= 120 and ax + a.size[0] <= 160
    assert len(legend.lay_out((160, 120), bars[:1], 2.5e-7, "top_left", length=220)) == 2  # one bar: room for both
