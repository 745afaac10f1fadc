"""The channels of a microscopy file add up in the preview, each with its own transfer
function, as microscopy viewers combine them.

Journey: a two-channel OME-TIFF imported through the TIFF operator gives two Volume
objects marked *Add to Others*; F12 with the VolViz engine in MIP mode shows their sum:
the image of both equals the image of each alone added (the oracle), within float
rounding, where compositing one over the other would hide the first behind the second.
"""

import numpy as np
import pytest

pytestmark = pytest.mark.gpu


def test_two_channels_add_up_in_f12(addon, scene, gpu_info, tmp_path):
    import bpy
    import tifffile

    z, y, x = np.meshgrid(np.arange(6), np.arange(10), np.arange(12), indexing="ij")
    dapi = np.exp(-((x - 4.0) ** 2 + (y - 5.0) ** 2) / 8.0) * np.ones_like(z)
    gfp = np.exp(-((x - 7.0) ** 2 + (y - 4.0) ** 2) / 6.0) * np.ones_like(z)
    stack = np.stack([dapi, gfp], axis=1).astype(np.float32)  # ZCYX
    tifffile.imwrite(
        tmp_path / "cells.ome.tif",
        stack,
        metadata={"axes": "ZCYX", "PhysicalSizeX": 0.5, "PhysicalSizeY": 0.5, "PhysicalSizeZ": 1.0,
                  "Channel": {"Name": ["DAPI", "GFP"]}},
    )  # fmt: skip
    assert bpy.ops.volviz.import_tiff(filepath=str(tmp_path / "cells.ome.tif"), frame_camera=False) == {"FINISHED"}
    objects = [o for o in scene.objects if o.type == "VOLUME" and o.volviz.is_volume]
    assert sorted(o.volviz.field_name for o in objects) == ["cells_DAPI", "cells_GFP"]
    assert all(o.volviz.additive for o in objects)
    for obj in objects:
        obj.volviz.preview_mode = "mip"
    # Half-micrometre voxels are under what OpenVDB holds: magnified by a power of ten (x1000,
    # to 0.5 mm), as the import reports; the camera frames the volume where it is.
    volume = addon.addon.grid_import.read_volumes(tmp_path / "cells.ome.tif")[0]
    assert volume.world_scale == pytest.approx(1e-3) and volume.voxel_size[0] == pytest.approx(5e-4)
    corners = addon.addon.scene_setup.volume_corners(scene)
    cam = addon.core.camera.frame_points(corners, 32, 28, direction=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0))
    addon.addon.scene_setup.add_camera(scene, cam)
    scene.render.engine, scene.render.film_transparent = "VOLVIZ", True
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 28, 100
    both = addon.addon.preview_engine.render_with_engine(scene)
    alone = []
    for shown in objects:
        for obj in objects:
            obj.hide_render = obj is not shown
        alone.append(addon.addon.preview_engine.render_with_engine(scene))
    assert min(image[..., :3].max() for image in alone) > 0.3, "each channel must show"
    np.testing.assert_allclose(both[..., :3], alone[0][..., :3] + alone[1][..., :3], rtol=0, atol=1e-6)
