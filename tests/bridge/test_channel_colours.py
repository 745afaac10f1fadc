"""The display colours microscopy files give their channels: OME-XML's ``Channel Color`` (a
signed 32-bit RGBA integer), an ImageJ hyperstack's LUTs (each LUT's brightest entry) and an
OME-Zarr image's ``omero.channels[].color`` (hex RGB), sRGB colours made scene-linear once
(``core.color_space``), each channel's ``Volume.channel_color``.

Journeys: a two-channel OME-TIFF (DAPI blue, GFP green) imported with ``import-grid``, its
objects' TFs in those colours and F12 of each channel alone blue and green; a two-channel
ImageJ time-lapse baked with ``bake --blend``, one Volume sequence per channel in its colour.
"""

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_ABS, FLOAT64_ROUNDING_ABS, LINEAR_COLOUR_QUOTED_ABS
from volviz.core.color_space import srgb_to_linear
from volviz.core.readers import read_grid
from volviz_objects import volviz_volumes

BLUE, GREEN = (0, 0, 255), (0, 255, 0)
ORANGE = (255, 128, 0)  # red set: its RGBA integer is negative as a signed 32-bit value
MID_GREEN = (0, 200, 0)  # a colour whose linear value is not its sRGB one


def _rgba_int(rgb) -> int:
    """OME-XML's Color: R, G, B, A bytes from the most significant, as a signed 32-bit integer."""
    value = (rgb[0] << 24) | (rgb[1] << 16) | (rgb[2] << 8) | 255
    return value - (1 << 32) if value >= 1 << 31 else value


def _linear(rgb) -> tuple:
    return tuple(float(c) for c in srgb_to_linear(np.asarray(rgb) / 255.0))


def _cells(nz=4, ny=10, nx=12):
    """Two channels' (z, y, x) stacks: DAPI's blob at the left, GFP's at the right."""
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    dapi = np.exp(-((x - 4.0) ** 2 + (y - 5.0) ** 2) / 8.0) * np.ones_like(z)
    gfp = np.exp(-((x - 7.0) ** 2 + (y - 4.0) ** 2) / 6.0) * np.ones_like(z)
    return dapi, gfp


def write_ome_tiff(path, colours, names=None):
    """An OME-TIFF with one channel per colour (ZCYX, half-micrometre voxels), tifffile's writer."""
    import tifffile

    dapi, gfp = _cells()
    channels = [dapi, gfp, 0.5 * (dapi + gfp)][: len(colours)]
    names = names or ["DAPI", "GFP", "mCherry"][: len(colours)]
    tifffile.imwrite(
        path,
        np.stack(channels, axis=1).astype(np.float32),
        metadata={"axes": "ZCYX", "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5, "PhysicalSizeZ": 1.0,
                  "Channel": {"Name": names, "Color": [_rgba_int(c) for c in colours]}},
    )  # fmt: skip
    return path


def _lut(rgb):
    """An ImageJ LUT (3, 256) uint8 ramping from black to ``rgb``."""
    ramp = np.arange(256) / 255.0
    return np.round(np.outer(rgb, ramp)).astype(np.uint8)


def write_imagej_time_lapse(path, colours, steps=2):
    """A two-channel ImageJ hyperstack (TZCYX, ImageJ's order), each channel with its LUT; the
    blobs grow brighter with time."""
    import tifffile

    dapi, gfp = _cells()
    stack = np.stack([np.stack([dapi, gfp], axis=1) * (1.0 + t) for t in range(steps)])  # T Z C Y X
    tifffile.imwrite(
        path,
        (1000 * stack).astype(np.uint16),
        imagej=True,
        metadata={"axes": "TZCYX", "mode": "composite", "LUTs": [_lut(c) for c in colours]},
    )
    return path


def write_ngff_channels(path, colours):
    """An NGFF 0.4 image (czyx, micrometres) whose omero metadata colours its channels (hex RGB)."""
    import zarr

    dapi, gfp = _cells()
    image = (1000 * np.stack([dapi, gfp])).astype(np.uint16)
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    root.create_array("0", shape=image.shape, chunks=image.shape, dtype=image.dtype)[:] = image
    axes = [{"name": "c", "type": "channel"}] + [{"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"]
    datasets = [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [1.0, 1.0, 0.5, 0.5]}]}]
    root.attrs["multiscales"] = [{"version": "0.4", "name": "cells", "axes": axes, "datasets": datasets}]
    root.attrs["omero"] = {"channels": [{"label": "DAPI", "color": colours[0]}, {"label": "GFP", "color": colours[1]}]}
    return path


# -- the readers ---------------------------------------------------------------------------------


def test_an_ome_tiffs_channel_colours_become_the_channels_linear_colours(tmp_path):
    path = write_ome_tiff(tmp_path / "cells.ome.tif", [BLUE, MID_GREEN, ORANGE])
    volumes = read_grid(path)
    assert [v.field_name for v in volumes] == ["cells_DAPI", "cells_GFP", "cells_mCherry"]
    for volume, rgb in zip(volumes, (BLUE, MID_GREEN, ORANGE), strict=True):
        assert volume.channel_color == pytest.approx(_linear(rgb), abs=FLOAT64_ROUNDING_ABS)
    assert volumes[1].channel_color[1] == pytest.approx(
        0.5776, abs=LINEAR_COLOUR_QUOTED_ABS
    )  # sRGB 200/255, linearised
    # White (OME's default Color, -1) is no colour; nor is a file that gives none: the channels'
    # TFs are then the preset's.
    white = write_ome_tiff(tmp_path / "white.ome.tif", [(255, 255, 255), GREEN])
    assert _rgba_int((255, 255, 255)) == -1
    assert read_grid(white)[0].channel_color is None and read_grid(white)[1].channel_color == (0.0, 1.0, 0.0)
    import tifffile

    dapi, gfp = _cells()
    tifffile.imwrite(tmp_path / "plain.ome.tif", np.stack([dapi, gfp], axis=1).astype(np.float32),
                     metadata={"axes": "ZCYX", "Channel": {"Name": ["DAPI", "GFP"]}})  # fmt: skip
    assert [v.channel_color for v in read_grid(tmp_path / "plain.ome.tif")] == [None, None]


def test_an_imagej_hyperstacks_luts_colour_its_channels_at_every_time_step(tmp_path):
    path = write_imagej_time_lapse(tmp_path / "movie.tif", [BLUE, MID_GREEN])
    for step in (0, 1):
        volumes = read_grid(path, time_step=step)
        assert [v.channel for v in volumes] == [0, 1]
        assert volumes[0].channel_color == pytest.approx(_linear(BLUE), abs=FLOAT64_ROUNDING_ABS)
        assert volumes[1].channel_color == pytest.approx(_linear(MID_GREEN), abs=FLOAT64_ROUNDING_ABS)


def test_an_ome_zarrs_omero_colours_colour_its_channels(tmp_path):
    path = write_ngff_channels(tmp_path / "cells.ome.zarr", ["0000FF", "00C800"])
    dapi, gfp = read_grid(path)
    assert (dapi.field_name, gfp.field_name) == ("cells_DAPI", "cells_GFP")
    assert dapi.channel_color == pytest.approx(_linear(BLUE), abs=FLOAT64_ROUNDING_ABS)
    assert gfp.channel_color == pytest.approx(_linear(MID_GREEN), abs=FLOAT64_ROUNDING_ABS)


# -- journeys ------------------------------------------------------------------------------------


def _channel_objects(scene):
    return sorted(volviz_volumes(scene), key=lambda o: o.volviz.field_name)


def _tf_colour(addon, obj) -> np.ndarray:
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    colours = tf.color_at(np.linspace(0.0, 1.0, 5))
    np.testing.assert_allclose(
        colours, np.broadcast_to(colours[0], colours.shape), atol=FLOAT32_ROUNDING_ABS
    )  # one colour
    return colours[0]


@pytest.mark.gpu
def test_an_imported_ome_tiff_shows_each_channel_in_its_colour_in_f12(addon, gpu_info, tmp_path):
    import bpy

    path = write_ome_tiff(tmp_path / "cells.ome.tif", [BLUE, GREEN])
    blend = tmp_path / "cells.blend"
    main = addon.cli.command_line.main
    assert main(["import-grid", str(path), "--out", str(tmp_path / "cells.vdb"), "--blend", str(blend)]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    dapi, gfp = objects = _channel_objects(scene)
    assert (dapi.volviz.field_name, gfp.volviz.field_name) == ("cells_DAPI", "cells_GFP")
    np.testing.assert_allclose(_tf_colour(addon, dapi), _linear(BLUE), atol=FLOAT32_ROUNDING_ABS)
    np.testing.assert_allclose(_tf_colour(addon, gfp), _linear(GREEN), atol=FLOAT32_ROUNDING_ABS)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 40, 32, 100
    scene.render.film_transparent = True
    for shown, (bright, dark) in zip(objects, ((2, (0, 1)), (1, (0, 2))), strict=True):
        for obj in objects:
            obj.hide_render = obj is not shown
        total = addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3].sum(axis=(0, 1))
        assert total[bright] > 0.5, f"{shown.name} must show"
        assert total[bright] > 20 * max(total[d] for d in dark), f"{shown.name} in its colour: {total}"


def test_a_baked_imagej_time_lapse_makes_one_sequence_per_channel_in_its_colour(addon, tmp_path):
    import bpy

    path = write_imagej_time_lapse(tmp_path / "movie.tif", [BLUE, GREEN], steps=2)
    blend = tmp_path / "movie.blend"
    main = addon.cli.command_line.main
    assert main(["bake", str(path), "--out", str(tmp_path / "baked"), "--blend", str(blend)]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    first, second = _channel_objects(bpy.context.scene)
    assert (first.volviz.field_name, second.volviz.field_name) == ("movie_c0", "movie_c1")
    for obj, rgb in ((first, BLUE), (second, GREEN)):
        assert obj.data.is_sequence and obj.data.frame_duration == 2 and obj.volviz.additive
        np.testing.assert_allclose(_tf_colour(addon, obj), _linear(rgb), atol=FLOAT32_ROUNDING_ABS)
