"""The channels of a microscopy file add up in the preview, each with its own transfer
function, as microscopy viewers combine them.

Journey: a two-channel OME-TIFF imported through the TIFF operator gives two Volume
objects marked *Add to Others*; F12 with the VolViz engine in MIP mode shows their sum:
the image of both equals the image of each alone added (the oracle), within float
rounding, where compositing one over the other would hide the first behind the second.
"""

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_ABS
from volviz_objects import volviz_volumes

pytestmark = pytest.mark.gpu


def _two_channel_tiff(path):
    """A two-channel OME-TIFF (DAPI, GFP), half-micrometre voxels."""
    import tifffile

    z, y, x = np.meshgrid(np.arange(6), np.arange(10), np.arange(12), indexing="ij")
    dapi = np.exp(-((x - 4.0) ** 2 + (y - 5.0) ** 2) / 8.0) * np.ones_like(z)
    gfp = np.exp(-((x - 7.0) ** 2 + (y - 4.0) ** 2) / 6.0) * np.ones_like(z)
    stack = np.stack([dapi, gfp], axis=1).astype(np.float32)  # ZCYX
    tifffile.imwrite(
        path,
        stack,
        metadata={"axes": "ZCYX", "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5, "PhysicalSizeZ": 1.0,
                  "Channel": {"Name": ["DAPI", "GFP"]}},
    )  # fmt: skip
    return path


def test_two_channels_add_up_in_f12(addon, scene, gpu_info, tmp_path):
    import bpy

    _two_channel_tiff(tmp_path / "cells.ome.tif")
    assert bpy.ops.volviz.import_tiff(filepath=str(tmp_path / "cells.ome.tif"), frame_camera=False) == {"FINISHED"}
    objects = volviz_volumes(scene)
    assert sorted(o.volviz.field_name for o in objects) == ["cells_DAPI", "cells_GFP"]
    assert all(o.volviz.additive for o in objects)
    for obj in objects:
        obj.volviz.preview_mode = "mip"
    # Half-micrometre voxels are magnified by a power of ten to 1 cm or more (x10^5, to 5 cm:
    # OpenVDB's and Cycles' placement), as the import reports; the camera frames the volume where it is.
    volume = addon.addon.bridge.import_grid.read_volumes(tmp_path / "cells.ome.tif")[0]
    assert volume.world_scale == pytest.approx(0.1) and volume.voxel_size[0] == pytest.approx(0.05)
    corners = addon.addon.bridge.scene_setup.volume_corners(scene)
    cam = addon.core.camera.frame_points(corners, 32, 28, direction=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0))
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    scene.render.engine, scene.render.film_transparent = "VOLVIZ", True
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 28, 100
    both = addon.addon.bridge.render_setup.render_with_engine(scene)
    alone = []
    for shown in objects:
        for obj in objects:
            obj.hide_render = obj is not shown
        alone.append(addon.addon.bridge.render_setup.render_with_engine(scene))
    assert min(image[..., :3].max() for image in alone) > 0.3, "each channel must show"
    np.testing.assert_allclose(both[..., :3], alone[0][..., :3] + alone[1][..., :3], rtol=0, atol=FLOAT32_ROUNDING_ABS)


def _png(path):
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.float64) / 255.0


def test_each_shown_channel_gets_its_own_colour_bar(addon, scene, gpu_info, tmp_path, volviz):
    """The legend of a microscopy file's channels: one colour bar per channel shown, each in
    its own TF's colours and titled with its channel's name, stacked in the frame without
    overlap; in a frame the render path composites (``frame_with_legends``, as ``render
    --legend`` and In Renders lay them), in ``volviz render --legend``'s PNG, and with one
    channel hidden from renders, its bar gone."""
    import bpy

    from tolerances import LEGEND_BAR_ABS, LEGEND_PNG_ABS
    from volviz.core import legend
    from volviz.core.color_space import linear_to_srgb, srgb_to_linear

    _two_channel_tiff(tmp_path / "cells.ome.tif")
    assert bpy.ops.volviz.import_tiff(filepath=str(tmp_path / "cells.ome.tif"), frame_camera=False) == {"FINISHED"}
    objects = {o.volviz.field_name: o for o in volviz_volumes(scene)}
    objects["cells_DAPI"].volviz.preset, objects["cells_GFP"].volviz.preset = "viridis", "magma"
    tfs = {name: addon.addon.bridge.tf_settings.transfer_function_of(o.volviz) for name, o in objects.items()}
    corners = addon.addon.bridge.scene_setup.volume_corners(scene)
    cam = addon.core.camera.frame_points(corners, 320, 240, direction=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0))
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    scene.render.engine = "VOLVIZ"
    overlay = addon.addon.bridge.legends
    camera = addon.addon.bridge.scene_snapshot.camera_from_blender(scene)

    placed = list(overlay.legends_for(scene, camera, None, color_bar=True, scale=False))
    assert len(placed) == 2, "one colour bar per channel"
    assert [bar.title for bar, _ in placed] == ["DAPI", "GFP"]
    frame = np.full((240, 320, 4), 0.5, np.float32)
    out = addon.addon.bridge.render_check.frame_with_legends(scene, frame, legend=True)
    boxes = []
    for (bar, (x, y)), field in zip(placed, ("cells_DAPI", "cells_GFP"), strict=True):
        w, h = bar.size
        assert 0 <= x and x + w <= 320 and 0 <= y and y + h <= 240, "inside the frame"
        boxes.append((x, y, x + w, y + h))
        # The bar as its channel's TF and title draw it, at the size the layout gave it.
        x0, top, x1, bottom = bar.bar
        alone = legend.color_bar(tfs[field], bar.title, bottom - top, x1 - x0, bar.font_size)
        np.testing.assert_array_equal(alone.rgba, bar.rgba)
        a = alone.rgba[..., 3:4]
        over_frame = srgb_to_linear(alone.rgba[..., :3]) * a + 0.5 * (1.0 - a)
        np.testing.assert_allclose(out[y : y + h, x : x + w, :3], over_frame, atol=LEGEND_BAR_ABS)
        u = 1.0 - (np.arange(bottom - top) + 0.5) / (bottom - top)
        column = linear_to_srgb(out[y + top : y + bottom, x + (x0 + x1) // 2, :3])
        np.testing.assert_allclose(column, linear_to_srgb(tfs[field].color_at(u)), atol=LEGEND_BAR_ABS)
    (ax0, ay0, ax1, ay1), (bx0, by0, bx1, by1) = boxes
    assert ax1 <= bx0 or bx1 <= ax0 or ay1 <= by0 or by1 <= ay0, "the bars overlap"

    # volviz render --legend: both bars in the PNG, each in its TF's colours.
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "cells.blend"))
    volviz("render", tmp_path / "cells.blend", "--engine", "preview", "--legend", "--out", tmp_path / "r.png")
    png = _png(tmp_path / "r.png")
    for (bar, (x, y)), field in zip(placed, ("cells_DAPI", "cells_GFP"), strict=True):
        x0, top, x1, bottom = bar.bar
        u = 1.0 - (np.arange(bottom - top) + 0.5) / (bottom - top)
        column = png[y + top : y + bottom, x + (x0 + x1) // 2]
        np.testing.assert_allclose(column, linear_to_srgb(tfs[field].color_at(u)), atol=LEGEND_PNG_ABS)

    # A channel hidden from renders has no bar in them.
    objects["cells_GFP"].hide_render = True
    ((bar, _),) = overlay.legends_for(scene, camera, None, color_bar=True, scale=False)
    assert bar.title == "DAPI"


def test_a_channel_alone_adds_its_whole_composite(addon, scene, gpu_info, tmp_path):
    """A channel drawn alone in the emission-absorption composite adds its premultiplied
    image: over a transparent black film, the same as the volume composited (not additive)
    within float rounding. Drawn with the colour times its alpha again, a dense channel was
    25 % darker than Cycles and the reference (the blend Blender calls ADDITIVE)."""
    import bpy

    _two_channel_tiff(tmp_path / "cells.ome.tif")
    assert bpy.ops.volviz.import_tiff(filepath=str(tmp_path / "cells.ome.tif"), frame_camera=True) == {"FINISHED"}
    objects = volviz_volumes(scene)
    assert all(o.volviz.additive and o.volviz.preview_mode == "composite" for o in objects)
    objects[0].hide_render = True
    scene.render.engine, scene.render.film_transparent = "VOLVIZ", True
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 28, 100
    added = addon.addon.bridge.render_setup.render_with_engine(scene)
    objects[1].volviz.additive = False
    composited = addon.addon.bridge.render_setup.render_with_engine(scene)
    assert composited[..., 3].max() > 0.5, "the channel must be dense somewhere"
    np.testing.assert_allclose(added[..., :3], composited[..., :3], rtol=0, atol=FLOAT32_ROUNDING_ABS)
