"""The transfer function on a Blender object: presets, points, bands, files, one source of truth."""

import json

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_ABS
from volviz.core import transfer_function as tfm


def _tf(addon, obj):
    return addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)


def _node_types(obj):
    return {n.bl_idname for n in obj.data.materials[0].node_tree.nodes}


def test_import_stores_the_default_tf_and_the_data_statistics(addon, volume_obj):
    settings = volume_obj.volviz
    assert settings.preset == "grey_ramp"
    assert (settings.data_min, settings.data_max) == (0.0, 2.0)
    assert len(settings.histogram) == 48 and settings.source_dtype == "float64"
    tf = _tf(addon, volume_obj)
    np.testing.assert_allclose(
        tf.lut(), tfm.preset("grey_ramp", tf.value_range, tf.max_extinction).lut(), atol=FLOAT32_ROUNDING_ABS
    )


def test_choosing_a_preset_fills_the_points_and_rebuilds_the_material(addon, volume_obj):
    volume_obj.volviz.preset = "cool_to_warm"
    tf = _tf(addon, volume_obj)
    # Blender stores the points as float32: compare the tables.
    np.testing.assert_allclose(
        tf.lut(), tfm.cool_to_warm(tf.value_range, tf.max_extinction).lut(), atol=FLOAT32_ROUNDING_ABS
    )
    assert "ShaderNodeTexImage" in _node_types(volume_obj)  # a colour map's 256 entries: the LUT image
    volume_obj.volviz.preset = "mri"  # a few points: ramps
    ramp = next(n for n in volume_obj.data.materials[0].node_tree.nodes if n.label == "colour")
    assert [round(e.position, 6) for e in ramp.color_ramp.elements] == [u for u, _ in tfm.MRI_COLORS]


def test_editing_a_point_changes_the_tf(addon, volume_obj):
    volume_obj.volviz.color_points[0].color = (0.1, 0.2, 0.3)
    assert _tf(addon, volume_obj).color_at(0.0) == pytest.approx([0.1, 0.2, 0.3])
    assert volume_obj.volviz.preset == "grey_ramp"  # editing a point leaves the label; saving says custom


def test_bands_switch_the_material_to_the_lut_image(addon, volume_obj):
    import bpy

    assert bpy.ops.volviz.tf_add(collection="bands") == {"FINISHED"}
    band = volume_obj.volviz.bands[0]
    band.centre, band.width, band.opacity = 0.5, 0.2, 0.5
    tf = _tf(addon, volume_obj)
    expected = tfm.merge_bands(
        [tfm.FeatureBand(band.centre, band.width, band.hue_scale, band.hue_shift, band.opacity)],
        tf.value_range,
        volume_obj.volviz.max_extinction,
    )
    np.testing.assert_allclose(tf.lut(), expected.lut(), atol=FLOAT32_ROUNDING_ABS)
    assert "ShaderNodeTexImage" in _node_types(volume_obj)


def test_save_and_load_round_trip_onto_another_object(addon, volume_obj, tmp_path):
    import bpy

    volume_obj.volviz.preset = "mri"
    volume_obj.volviz.log_scale = True
    volume_obj.volviz.value_min = 0.01
    saved = _tf(addon, volume_obj)
    assert bpy.ops.volviz.tf_save(filepath=str(tmp_path / "tf.json")) == {"FINISHED"}
    assert json.loads((tmp_path / "tf.json").read_text())["log_scale"] is True
    np.save(tmp_path / "h.npy", np.ones((3, 3, 3)))
    bpy.ops.volviz.import_grid(filepath=str(tmp_path / "h.npy"))
    other = bpy.context.active_object
    assert other != volume_obj
    assert bpy.ops.volviz.tf_load(filepath=str(tmp_path / "tf.json")) == {"FINISHED"}
    loaded = _tf(addon, other)
    assert loaded.log_scale and loaded.value_range == pytest.approx(saved.value_range)
    np.testing.assert_allclose(loaded.lut(), saved.lut(), atol=FLOAT32_ROUNDING_ABS)
    assert "ShaderNodeMath" in _node_types(other)


def test_an_invalid_range_while_typing_keeps_the_last_material(addon, volume_obj):
    before = volume_obj.data.materials[0].node_tree.nodes["Map Range"].inputs["From Max"].default_value
    volume_obj.volviz.value_max = volume_obj.volviz.value_min - 1.0  # invalid for a moment
    after = volume_obj.data.materials[0].node_tree.nodes["Map Range"].inputs["From Max"].default_value
    assert after == before


def test_a_bad_tf_file_is_reported(addon, volume_obj, tmp_path):
    import bpy

    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(RuntimeError, match="not a VolViz transfer function"):
        bpy.ops.volviz.tf_load(filepath=str(tmp_path / "bad.json"))
