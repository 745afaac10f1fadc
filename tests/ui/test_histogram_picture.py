"""The TF panel's histogram picture of an imported volume: the image the panel shows holds
``core.histogram_image``'s picture of the volume's own histogram under its TF, and is redrawn
when the TF changes."""

import numpy as np


def test_the_panel_picture_follows_the_data_and_the_tf(addon, scene, tmp_path):
    import bpy

    data = np.random.default_rng(1).gamma(2.0, 1.0, (20, 20, 20)).astype(np.float32)
    np.save(tmp_path / "g.npy", data)
    assert bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy")) == {"FINISHED"}
    obj = bpy.context.active_object
    panels, core = addon.addon.ui.panels, addon.core
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    image = panels.histogram_picture(obj, tf)
    expected = core.histogram_image.histogram_image(
        list(obj["volviz_histogram"]), tuple(obj["volviz_histogram_range"]), tf, log_counts=obj.volviz.histogram_log
    )
    shown = np.array(image.pixels[:], dtype=np.float32).reshape(expected.shape)
    np.testing.assert_allclose(shown, expected, atol=1e-6)
    stats = core.value_statistics.value_statistics(core.volume.Volume(data, np.eye(4)))
    assert list(obj["volviz_histogram"]) == list(stats.fine_counts)  # every voxel's, not a sample's
    obj.volviz.value_max = obj.volviz.value_max / 2  # the user narrows the TF: the picture follows
    narrowed = panels.histogram_picture(obj, addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz))
    assert not np.allclose(np.array(narrowed.pixels[:]).reshape(expected.shape), expected)
