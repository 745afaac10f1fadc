"""Label maps: integer IDs never blended, a colour each, each shown or hidden.

The oracle is the label table and each label's mask interpolated (what Cycles reads from
the VDB's mask grids): seen straight through a slab of two labels (1 on the left, 3 on the
right), every pixel is label 1's colour, label 3's, or between the two voxels' centres their
trilinear blend, never label 2's (which the IDs' linear interpolation would pass through);
a hidden label's mask takes its extinction and colour away.
"""

import math

import numpy as np
import pytest

from tolerances import LABEL_ABSENT_MAX, LABEL_BLEND_ABS, LABEL_COLOUR_ABS, LABEL_SHOWN_MIN_RATIO
from volviz.core import camera
from volviz.core.errors import VolVizError
from volviz.core.label_maps import label_ids
from volviz.core.preview_settings import PreviewSettings
from volviz.core.volume import Volume, affine_from_voxel_size

COLOURS = {1: (1.0, 0.0, 0.0), 2: (0.0, 1.0, 0.0), 3: (0.0, 0.0, 1.0)}
EXTINCTION = 50.0  # per metre: 1 m of slab is opaque


def test_label_ids_are_checked_integers():
    assert label_ids(np.array([[[0, 3], [1, 3]]], float)) == (1, 3)
    with pytest.raises(VolVizError, match="integer IDs"):
        label_ids(np.array([[[0.0, 2.5]]]))
    with pytest.raises(VolVizError, match="label IDs must be"):
        label_ids(np.array([[[-1.0]]]))


def _two_labels():
    data = np.zeros((8, 4, 10), np.float32)
    data[:4] = 1.0
    data[4:] = 3.0
    return Volume(data, affine_from_voxel_size(0.1))


@pytest.mark.gpu
def test_the_preview_never_blends_label_ids(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    LabelTable = addon.core.label_maps.LabelTable  # the installed add-on's class, as its renderer checks
    volume = _two_labels()
    table = LabelTable(tuple((k, rgb, True) for k, rgb in COLOURS.items()), extinction=EXTINCTION)
    c2w = camera.look_at((0.35, 0.15, 5.0), (0.35, 0.15, 0.0), up=(0, 1, 0))
    cam = camera.Camera.orthographic(c2w, 64, 8, 0.8, clip_start=1.0, clip_end=10.0)
    settings = PreviewSettings(samples_per_voxel=4.0, empty_skip=False)
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, table), cam, settings)
    opacity = 1.0 - math.exp(-EXTINCTION * 1.0)  # 10 voxels of 0.1 m along z
    rgb = image[4, :, :3] / opacity
    # Label 1's and label 3's masks interpolated, as Cycles reads them: between the centres of
    # voxels 3 and 4 (x = 0.30 and 0.40 m) the colour goes from red to blue, never through label
    # 2's green (the IDs' linear interpolation would pass it). Pixel centres 0.8 / 64 apart from
    # x = -0.05.
    x = -0.05 + (np.arange(64) + 0.5) * 0.8 / 64
    blue = np.clip((x - 0.30) / 0.1, 0.0, 1.0)
    np.testing.assert_allclose(rgb, np.c_[1.0 - blue, np.zeros_like(x), blue], atol=LABEL_BLEND_ABS)
    hidden = LabelTable(((1, COLOURS[1], False), (3, COLOURS[3], True)), extinction=EXTINCTION)
    image = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, hidden), cam, settings)
    np.testing.assert_allclose(image[4, :, 3], 1.0 - np.exp(-EXTINCTION * 1.0 * blue), atol=LABEL_BLEND_ABS)
    shown = image[4, blue > 0]
    np.testing.assert_allclose(
        shown[:, :3] / shown[:, 3:], np.broadcast_to([0.0, 0.0, 1.0], (len(shown), 3)), atol=LABEL_BLEND_ABS
    )


@pytest.mark.gpu
@pytest.mark.cycles
def test_a_nifti_label_map_renders_its_labels_in_f12_and_cycles(addon, scene, gpu_info, tmp_path):
    """Journey: a NIfTI whose header says "label map" (intent 1002) imported through the
    NIfTI operator: a label object (IDs 1 and 3, a colour each); F12 with the VolViz engine
    and Cycles (from the VDB's mask grids) both show label 1's and label 3's colours and no
    ID between them (the green label 2 of a naive interpolation); a hidden label vanishes
    from both."""
    import bpy
    import nibabel

    from volviz.core.effects import Effects

    image = nibabel.Nifti1Image(_two_labels().data.astype(np.int16), np.diag([0.1, 0.1, 0.1, 1.0]))
    image.header.set_intent("label")
    image.header.set_xyzt_units("meter")  # 0.1 m voxels, as the camera frames them (no unit stated: millimetres)
    nibabel.save(image, tmp_path / "seg.nii")
    assert bpy.ops.volviz.import_nifti(filepath=str(tmp_path / "seg.nii"), frame_camera=False) == {"FINISHED"}
    obj = bpy.context.active_object
    settings = obj.volviz
    assert settings.is_labels and [label.label_id for label in settings.labels] == [1, 3]
    settings.labels[0].color, settings.labels[1].color = COLOURS[1], COLOURS[3]
    settings.max_extinction = EXTINCTION
    c2w = camera.look_at((0.35, 0.15, 5.0), (0.35, 0.15, 0.0), up=(0, 1, 0))
    addon.addon.bridge.scene_setup.add_camera(scene, camera.Camera.orthographic(c2w, 32, 8, 0.8, 1.0, 10.0))
    addon.addon.bridge.scene_setup.set_world_color(scene, (0.0, 0.0, 0.0), 1.0)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 8, 100
    x = -0.05 + (np.arange(32) + 0.5) * 0.8 / 32
    left, right = x < 0.3, x > 0.4
    opacity = 1.0 - math.exp(-EXTINCTION * 1.0)

    def renders():
        preview = addon.addon.bridge.render_setup.render_with_engine(scene)[4, :, :3]
        addon.addon.bridge.cycles_render.configure_cycles(
            scene,
            Effects.for_medium(albedo=0.0, emission=True, environment=False),
            addon.addon.bridge.cycles_render.CyclesSettings(samples=16),
        )
        return preview, addon.addon.bridge.cycles_render.render_cycles(scene)[4, :, :3]

    preview, cycles = renders()
    for image in (preview, cycles):
        assert image[:, 1].max() < LABEL_ABSENT_MAX, "no ID between 1 and 3 (label 2 is green)"
        np.testing.assert_allclose(
            image[left], np.broadcast_to(np.array(COLOURS[1]) * opacity, image[left].shape), atol=LABEL_COLOUR_ABS
        )
        np.testing.assert_allclose(
            image[right], np.broadcast_to(np.array(COLOURS[3]) * opacity, image[right].shape), atol=LABEL_COLOUR_ABS
        )
    settings.labels[0].visible = False
    preview, cycles = renders()
    for image in (preview, cycles):
        assert image[left].max() < LABEL_ABSENT_MAX and image[right, 2].min() > LABEL_SHOWN_MIN_RATIO * opacity


@pytest.mark.mitsuba
def test_the_emission_reference_blends_label_masks_as_the_preview(addon):
    """volviz_ea (Dr.Jit) classifies a label map by its 8 voxels' table entries, as the
    preview and Cycles' mask grids do: the slab's red-to-blue blend between the voxel centres
    and a hidden label's mask taken away, against the same closed form; and the installed
    extension's copy of the module, rendering after the source tree's in the same process,
    draws the same labels (each copy reaches its own integrator and LabelTable)."""
    from volviz.core.label_maps import LabelTable  # the class the reference module checks for
    from volviz.reference.emission_absorption import render_reference

    c2w = camera.look_at((0.35, 0.15, 5.0), (0.35, 0.15, 0.0), up=(0, 1, 0))
    cam = camera.Camera.orthographic(c2w, 64, 8, 0.8, clip_start=1.0, clip_end=10.0)
    installed = addon.core.label_maps.LabelTable(((1, COLOURS[1], False), (3, COLOURS[3], True)), extinction=EXTINCTION)
    volume = addon.core.volume.Volume(_two_labels().data, _two_labels().index_to_world)
    first = addon.reference.emission_absorption.render_reference(volume, installed, cam)  # registers first
    x = -0.05 + (np.arange(64) + 0.5) * 0.8 / 64
    blue = np.clip((x - 0.30) / 0.1, 0.0, 1.0)
    table = LabelTable(tuple((k, rgb, True) for k, rgb in COLOURS.items()), extinction=EXTINCTION)
    image = render_reference(_two_labels(), table, cam)
    opacity = 1.0 - math.exp(-EXTINCTION * 1.0)
    np.testing.assert_allclose(
        image[4, :, :3] / opacity, np.c_[1.0 - blue, np.zeros_like(x), blue], atol=LABEL_BLEND_ABS
    )
    hidden = LabelTable(((1, COLOURS[1], False), (3, COLOURS[3], True)), extinction=EXTINCTION)
    image = render_reference(_two_labels(), hidden, cam)
    np.testing.assert_allclose(image[4, :, 3], 1.0 - np.exp(-EXTINCTION * 1.0 * blue), atol=LABEL_BLEND_ABS)
    again = addon.reference.emission_absorption.render_reference(volume, installed, cam)  # after the source's
    np.testing.assert_array_equal(again, image)
    np.testing.assert_array_equal(first, image)
