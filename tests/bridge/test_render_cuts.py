"""The clip box and a clip plane cut Cycles and EEVEE renders where they cut the preview.

A box of constant value (flat opacity, so the cut is the only edge inside it), clipped to
the first 60 % of x, seen head-on: the cut's sub-pixel position along each image row is
where the intensity falls half-way from the inside level to the outside one. The oracle is
the preview's own cut (F12 with the VolViz engine); Cycles and EEVEE (emission style, a
black world) must put it within ``CUT_EDGE_PX``.
"""

import math

import numpy as np
import pytest

from tolerances import CUT_EDGE_PX

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

SIZE = (64, 40)
CLIP_X = 0.6


def _clipped_box(addon, scene, tmp_path):
    import bpy

    data = np.ones((20, 12, 10), np.float32)
    np.save(tmp_path / "box.npy", data)
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "box.npy"), use_voxel_size=True, voxel_size=(0.1, 0.1, 0.1), frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    settings = obj.volviz
    settings.style = "emission"
    settings.value_min, settings.value_max, settings.max_extinction = 0.0, 2.0, 4.0  # value 1: mid-ramp
    settings.use_clip_box = True
    settings.clip_max = (CLIP_X, 1.0, 1.0)
    centre = np.array([0.95, 0.55, 0.45])
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(centre + (0.0, -4.0, 0.0), centre), *SIZE, math.radians(40), 1.0, 10.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, camera)
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.0, 0.0, 0.0), 1.0)
    return obj


def _cut_columns(image) -> np.ndarray:
    """Per row through the box's middle, the sub-pixel x where the intensity falls to half
    of the inside level (the box's left part) on its way to the right."""
    h = image.shape[0]
    intensity = image[..., :3].mean(axis=-1)
    cuts = []
    for row in intensity[h // 2 - 4 : h // 2 + 4]:
        inside = np.median(row[row.size // 4 : row.size // 2])
        half = 0.5 * inside
        c = int(np.nonzero((row[:-1] >= half) & (row[1:] < half))[0][-1])
        cuts.append(c + 0.5 + (row[c] - half) / (row[c] - row[c + 1]))  # pixel centres at c + 1/2
    return np.array(cuts)


def test_the_clip_box_cuts_cycles_and_eevee_where_it_cuts_the_preview(addon, scene, gpu_info, tmp_path):
    obj = _clipped_box(addon, scene, tmp_path)
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    preview = addon.addon.bridge.render_setup.render_with_engine(scene)
    expected = _cut_columns(preview)
    unclipped_edge = addon.addon.bridge.scene_snapshot.camera_from_blender(scene).project(
        [np.array(obj.matrix_world)[:3, :3] @ (2.0, 0.6, 0.5)]
    )[0, 0]
    assert expected.mean() < unclipped_edge - 5, "the preview must cut the box"

    from volviz.core.effects import Effects

    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=True, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=64),
    )
    cycles = _cut_columns(addon.addon.bridge.cycles_render.render_cycles(scene))
    np.testing.assert_allclose(cycles, expected, atol=CUT_EDGE_PX)

    addon.addon.bridge.eevee_render.configure_eevee(scene)
    eevee = _cut_columns(addon.addon.bridge.eevee_render.render_eevee(scene))
    np.testing.assert_allclose(eevee, expected, atol=CUT_EDGE_PX)


def test_an_oblique_clip_plane_cuts_cycles_and_eevee_where_it_cuts_the_preview(addon, scene, gpu_info, tmp_path):
    """A plane object tilted 25 degrees about the view axis, added with Add Clip Plane and
    moved by hand, keeps the box's left part: a slanted cut, checked row by row."""
    import bpy

    from volviz.core.effects import Effects

    obj = _clipped_box(addon, scene, tmp_path)
    obj.volviz.use_clip_box = False
    assert bpy.ops.volviz.add_clip_plane() == {"FINISHED"}
    plane = obj.volviz.clip_plane
    plane.location = (1.2, 0.6, 0.5)
    plane.rotation_euler = (0.0, math.radians(-90 - 25), 0.0)  # +Z turned to -x, tilted about y
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    expected = _cut_columns(addon.addon.bridge.render_setup.render_with_engine(scene))
    assert np.ptp(expected) > 1.0, "the cut must be slanted"
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=True, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=64),
    )
    np.testing.assert_allclose(
        _cut_columns(addon.addon.bridge.cycles_render.render_cycles(scene)), expected, atol=CUT_EDGE_PX
    )
    addon.addon.bridge.eevee_render.configure_eevee(scene)
    np.testing.assert_allclose(
        _cut_columns(addon.addon.bridge.eevee_render.render_eevee(scene)), expected, atol=CUT_EDGE_PX
    )


def _kept(image) -> np.ndarray:
    """Pixels brighter than half the box's inside level."""
    intensity = image[..., :3].mean(axis=-1)
    return intensity > 0.5 * np.percentile(intensity, 99)


def test_several_clip_planes_cut_the_preview_and_cycles_alike(addon, scene, gpu_info, tmp_path):
    """Two planes added with Add Clip Plane (the second goes to More Clip Planes) cut a
    corner off the box: Cycles keeps the pixels the preview keeps, up to one pixel at the cut."""
    import bpy
    from scipy import ndimage

    from volviz.core.effects import Effects

    obj = _clipped_box(addon, scene, tmp_path)
    obj.volviz.use_clip_box = False
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.render.resolution_percentage = 100
    assert bpy.ops.volviz.add_clip_plane() == {"FINISHED"}
    first = obj.volviz.clip_plane
    first.location, first.rotation_euler = (1.3, 0.6, 0.5), (0.0, math.radians(-90 - 20), 0.0)
    one_plane = _kept(addon.addon.bridge.render_setup.render_with_engine(scene))
    assert bpy.ops.volviz.add_clip_plane() == {"FINISHED"}
    assert len(obj.volviz.more_clip_planes) == 1
    second = obj.volviz.more_clip_planes[0].plane
    second.location, second.rotation_euler = (0.9, 0.6, 0.7), (math.radians(180 - 15), 0.0, 0.0)  # +Z down
    bpy.context.view_layer.update()
    preview = _kept(addon.addon.bridge.render_setup.render_with_engine(scene))
    assert preview.sum() < one_plane.sum() - 40, "the second plane must cut too"
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=True, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=64),
    )
    cycles = _kept(addon.addon.bridge.cycles_render.render_cycles(scene))
    edge = preview ^ ndimage.binary_erosion(preview)
    near_edge = ndimage.binary_dilation(edge, iterations=int(math.ceil(CUT_EDGE_PX)))
    assert not np.any((cycles != preview) & ~near_edge)
    assert bpy.ops.volviz.remove_clip_plane(index=0) == {"FINISHED"}
    assert np.array_equal(_kept(addon.addon.bridge.render_setup.render_with_engine(scene)), one_plane)
