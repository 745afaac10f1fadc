"""The viewport probe's status line for a ray through a moved, scaled volume (the modal
operator's mouse events need a window; this is what it shows for the ray under the mouse)."""

import numpy as np


def test_the_status_line_reads_the_placed_volume(addon, scene, tmp_path):
    import bpy

    np.save(tmp_path / "ramp.npy", np.tile(np.arange(11, dtype=np.float32)[:, None, None], (1, 11, 11)))
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "ramp.npy"), use_voxel_size=True, voxel_size=(0.1,) * 3)
    volume = bpy.context.active_object
    volume.location, volume.scale = (5.0, 0.0, 0.0), (2.0, 2.0, 2.0)
    bpy.context.view_layer.update()
    volume.volviz.max_extinction = 1e-6  # see-through: the largest value along the ray
    status = addon.operators.viewport_probe.status_for_ray
    probe = addon.core.ray_probe.probe_ray
    placed = addon.operators.viewport_probe.placed_volume(volume)
    corner = placed.index_to_world[:3, 3]
    # A ray along -y through x = corner + 1.2 (world), i.e. 6 voxels of 0.2 in: the value 6.
    origin, direction = corner + [1.2, 5.0, 1.0], np.array([0.0, -1.0, 0.0])
    found = probe(placed, addon.addon.bridge.tf_settings.transfer_function_of(volume.volviz), origin, direction)
    assert found.how == "largest" and abs(found.value - 6.0) < 1e-5
    assert status(volume, origin, direction).startswith(f"{volume.name}: ramp 6 ")
    assert "misses" in status(volume, corner + [-9.0, 5.0, 1.0], direction)
