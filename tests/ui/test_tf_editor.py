"""The TF in Blender's own widgets: an edit in the ColorRamp or the curve changes the
preview's LUT and the Cycles material to the same colour and extinction; the points and the
widgets stay in step through presets, files, saving and reopening."""

import numpy as np
import pytest

from tolerances import (
    FLOAT32_ROUNDING_ABS,
    TF_EDITOR_ABS,
    TF_EDITOR_FIT_SRGB_ABS,
    TF_EDITOR_LUT_ABS,
    TF_EDITOR_SAMPLED_ABS,
)
from volviz.core.color_space import linear_to_srgb

U = np.linspace(0.0, 1.0, 37)


def _tf(addon, obj):
    return addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)


def _editor(addon, obj):
    return addon.addon.bridge.tf_widgets.nodes_of(obj)


def _preview_lut(addon, obj):
    """The TF the preview's LUT texture is sampled from (``lut()``), at U: colour, extinction.
    1D textures cannot be read back; ``_preview_mip`` checks what the shader makes of it."""
    tf = _tf(addon, obj)
    return np.concatenate([tf.color_at(U), tf.extinction_at(U)[:, None]], axis=1)


def _preview_mip(addon, obj):
    """The object's GPU preview in MIP, straight down z with one pixel per voxel column, and
    the normalised value u each pixel shows (the column's top voxel: the fixture's values
    rise with k, and trilinear sampling at voxel centres reproduces them)."""
    import bpy

    from volviz.core import camera
    from volviz.core.preview_settings import PreviewSettings

    (volume,) = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath))
    nx, ny, nz = volume.shape
    centre = volume.index_to_world_points([((nx - 1) / 2, (ny - 1) / 2, (nz - 1) / 2)])[0]
    world = np.array(obj.matrix_world)
    centre = (world @ np.append(centre, 1.0))[:3]
    c2w = camera.look_at(centre + (0, 0, 50.0), centre, up=(0, 1, 0))
    cam = camera.Camera.orthographic(c2w, nx, ny, nx * volume.voxel_size[0], clip_start=1.0, clip_end=100.0)
    image = addon.addon.bridge.preview_render.render_object_preview(obj, cam, PreviewSettings(mode="mip"))
    top = volume.data[:, :, -1].T[::-1]  # rows from the top of the image (+y up)
    return image, _tf(addon, obj).normalise(top)


def _cycles(obj):
    """(colour, relative extinction) of the Cycles material's TF ramps at U."""
    nodes = obj.data.materials[0].node_tree.nodes
    color = next(n for n in nodes if n.label == "colour").color_ramp
    ext = next(n for n in nodes if n.label == "extinction").color_ramp
    return np.array([color.evaluate(u)[:3] for u in U]), np.array([ext.evaluate(u)[3] for u in U])


def _ramp(ramp):
    return np.array([ramp.color_ramp.evaluate(float(u))[:3] for u in U])


def _curve(curve):
    mapping = curve.mapping
    mapping.initialize()
    return np.array([mapping.evaluate(mapping.curves[0], float(u)) for u in U])


def test_an_import_gets_the_widgets_showing_its_tf(addon, gpu_info, volume_obj):
    ramp, curve = _editor(addon, volume_obj)
    tf = _tf(addon, volume_obj)
    assert len(ramp.color_ramp.elements) <= 32
    np.testing.assert_allclose(linear_to_srgb(_ramp(ramp)), linear_to_srgb(tf.color_at(U)), atol=TF_EDITOR_FIT_SRGB_ABS)
    np.testing.assert_allclose(
        _curve(curve) * volume_obj.volviz.max_extinction, tf.extinction_at(U), atol=FLOAT32_ROUNDING_ABS
    )
    assert volume_obj.volviz.tf_editor.name.startswith(".VolViz TF")


def test_a_ramp_edit_drives_the_preview_lut_and_the_cycles_material(addon, gpu_info, volume_obj):
    import bpy

    ramp, curve = _editor(addon, volume_obj)
    elements = ramp.color_ramp.elements
    while len(elements) > 2:
        elements.remove(elements[1])
    elements[0].position, elements[0].color = 0.0, (0.05, 0.1, 0.6, 1.0)
    elements[1].position, elements[1].color = 1.0, (0.9, 0.8, 0.1, 1.0)
    elements.new(0.4).color = (0.8, 0.1, 0.2, 1.0)
    bpy.context.view_layer.update()  # the depsgraph update a widget's edit causes
    settings = volume_obj.volviz
    assert len(settings.color_points) == 3 and settings.preset == "custom"
    expected = _ramp(ramp)
    lut = _preview_lut(addon, volume_obj)
    np.testing.assert_allclose(lut[:, :3], expected, atol=TF_EDITOR_ABS)
    color, _ = _cycles(volume_obj)
    np.testing.assert_allclose(color, expected, atol=TF_EDITOR_ABS)
    image, u = _preview_mip(addon, volume_obj)
    shown = np.array([[ramp.color_ramp.evaluate(float(a))[:3] for a in row] for row in u])
    np.testing.assert_allclose(image[..., :3], shown, atol=TF_EDITOR_LUT_ABS)


def test_a_curve_edit_drives_the_extinction(addon, gpu_info, volume_obj):
    ramp, curve = _editor(addon, volume_obj)
    points = curve.mapping.curves[0].points
    points.new(0.5, 0.8).handle_type = "VECTOR"
    points[0].location = (0.0, 0.1)
    curve.mapping.update()
    addon.addon.ui.tf_editor.reconcile_all()  # what the panel's redraw schedules
    sigma_max = volume_obj.volviz.max_extinction
    expected = np.interp(U, [0.0, 0.5, 1.0], [0.1, 0.8, 1.0])
    np.testing.assert_allclose(_curve(curve), expected, atol=FLOAT32_ROUNDING_ABS)
    np.testing.assert_allclose(_preview_lut(addon, volume_obj)[:, 3], expected * sigma_max, rtol=TF_EDITOR_ABS)
    _, relative = _cycles(volume_obj)
    np.testing.assert_allclose(relative, expected, atol=TF_EDITOR_ABS)


def test_smooth_ramps_and_curves_are_sampled(addon, gpu_info, volume_obj):
    ramp, curve = _editor(addon, volume_obj)
    ramp.color_ramp.interpolation = "B_SPLINE"
    elements = ramp.color_ramp.elements
    while len(elements) > 2:
        elements.remove(elements[1])
    elements.new(0.3).color = (1.0, 0.0, 0.0, 1.0)
    curve.mapping.curves[0].points.new(0.3, 0.7)  # an AUTO (smooth) handle
    curve.mapping.update()
    addon.addon.ui.tf_editor.reconcile_all()
    assert len(volume_obj.volviz.color_points) == 256
    lut = _preview_lut(addon, volume_obj)
    np.testing.assert_allclose(lut[:, :3], _ramp(ramp), atol=TF_EDITOR_SAMPLED_ABS)
    np.testing.assert_allclose(lut[:, 3] / volume_obj.volviz.max_extinction, _curve(curve), atol=TF_EDITOR_SAMPLED_ABS)


def test_a_preset_rewrites_the_widgets_and_a_reversal_flips_them(addon, gpu_info, volume_obj):
    settings = volume_obj.volviz
    settings.preset = "turbo"
    ramp, _ = _editor(addon, volume_obj)
    forward = _ramp(ramp)
    np.testing.assert_allclose(linear_to_srgb(forward), linear_to_srgb(_tf(addon, volume_obj).color_at(U)),
                               atol=TF_EDITOR_FIT_SRGB_ABS)  # fmt: skip
    settings.preset_reversed = True
    np.testing.assert_allclose(
        linear_to_srgb(_ramp(ramp)), linear_to_srgb(forward[::-1]), atol=2 * TF_EDITOR_FIT_SRGB_ABS
    )
    # Changing the range alone leaves a hand-made ramp alone (its points did not change).
    before = [tuple(e.color) for e in ramp.color_ramp.elements]
    settings.value_max = 5.0
    assert [tuple(e.color) for e in ramp.color_ramp.elements] == before


def test_the_widgets_survive_saving_and_reopening(addon, gpu_info, volume_obj, tmp_path):
    import bpy

    ramp, _ = _editor(addon, volume_obj)
    ramp.color_ramp.elements[0].color = (0.0, 0.5, 0.0, 1.0)
    bpy.context.view_layer.update()
    path = tmp_path / "tf.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    obj = next(o for o in bpy.data.objects if o.volviz.is_volume)
    ramp, _ = _editor(addon, obj)
    assert tuple(ramp.color_ramp.elements[0].color)[:3] == pytest.approx((0.0, 0.5, 0.0))
    assert _tf(addon, obj).color_at(0.0) == pytest.approx((0.0, 0.5, 0.0), abs=FLOAT32_ROUNDING_ABS)
    ramp.color_ramp.elements[0].color = (0.7, 0.0, 0.0, 1.0)  # the handler still listens
    bpy.context.view_layer.update()
    assert _tf(addon, obj).color_at(0.0) == pytest.approx((0.7, 0.0, 0.0), abs=FLOAT32_ROUNDING_ABS)


def test_an_import_failing_in_the_editor_leaves_nothing_behind(addon, scene, tmp_path, monkeypatch):
    import bpy

    def broken(obj):
        raise ValueError("the editor broke")

    monkeypatch.setattr(addon.addon.bridge.tf_widgets, "write_editor", broken)
    before = (len(bpy.data.node_groups), len(bpy.data.objects), len(bpy.data.volumes), len(bpy.data.materials))
    np.save(tmp_path / "g.npy", np.ones((3, 3, 3)))
    with pytest.raises(RuntimeError, match="g.npy"):
        bpy.ops.volviz.import_grid(filepath=str(tmp_path / "g.npy"))
    after = (len(bpy.data.node_groups), len(bpy.data.objects), len(bpy.data.volumes), len(bpy.data.materials))
    assert after == before
