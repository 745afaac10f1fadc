"""The real-data gallery: files that the readers' own libraries ship (nibabel's MRIs, MGZ,
MINC and AFNI files, pydicom's multi-frame RT dose) and files written by the libraries as
their users write them (an MRC map with mrcfile, an OME-Zarr image with zarr, a label map
with nibabel), each imported as a user does (``import-grid --blend``: its default preset,
the default look, the framing camera) and rendered as saved:

* ``volviz check`` (Cycles against the deterministic reference ``volviz_ea``) must PASS
  with the power to see a 1 % bias of the image mean (its default);
* F12 in the VolViz engine must agree with the check's independent Cycles runs (its
  ``--keep-runs`` images) within their noise (``compare_to_deterministic``, the engine
  supersampled to the pixel box Cycles' box filter integrates);
* EEVEE, set up as ``render --engine eevee`` sets it, within EEVEE_VOLUME_BIAS of the engine.

The faces of several of these files are not 0 (an MRI cut by its box): the case where
Cycles rendered 9.4 % darker than the preview before VDBs held a ring of their faces.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from tolerances import EEVEE_STEEP_TF_BIAS, EEVEE_VOLUME_BIAS, GALLERY_DETECTABLE_BIAS
from volviz_objects import volviz_volumes

pytestmark = [pytest.mark.gpu, pytest.mark.cycles, pytest.mark.mitsuba]

SIZE = (64, 48)
SUPERSAMPLE = 4
CYCLES_RUNS, CYCLES_SPP = 3, 32  # the journeys' own Cycles runs


def _nibabel(name: str) -> Path:
    import nibabel

    return Path(nibabel.__file__).parent / "tests" / "data" / name


def _pydicom(name: str) -> Path:
    import pydicom.data

    return Path(pydicom.data.get_testdata_file(name))


def _blob(shape, centre, width):
    axes = np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij")
    return np.exp(-sum((a - c) ** 2 for a, c in zip(axes, centre, strict=True)) / (2 * width**2))


def _mrc_map(folder: Path) -> Path:
    """A cryo-EM-like density map: two blobs in angstrom voxels, written by mrcfile."""
    import mrcfile

    data = (_blob((20, 24, 28), (9, 11, 12), 5.0) + 0.6 * _blob((20, 24, 28), (12, 15, 18), 3.5)).astype(np.float32)
    path = folder / "map.mrc"
    with mrcfile.new(path, overwrite=True) as mrc:
        mrc.set_data(data)
        mrc.voxel_size = 1.2
    return path


def _ome_zarr(folder: Path) -> Path:
    """An NGFF 0.4 image (zyx, uint16, micrometre voxels): a cell-like shell, written by zarr."""
    import zarr

    shape = (16, 28, 24)
    zz, yy, xx = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    r = np.sqrt(((zz - 8) / 6.0) ** 2 + ((yy - 14) / 11.0) ** 2 + ((xx - 12) / 9.0) ** 2)
    image = (4000 * np.exp(-(((r - 0.8) / 0.15) ** 2)) + 300 * np.exp(-(r**2) / 0.1)).astype(np.uint16)
    path = folder / "cell.ome.zarr"
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    root.create_array("0", shape=image.shape, chunks=(8, 14, 12), dtype=image.dtype)[:] = image
    axes = [{"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"]
    datasets = [{"path": "0", "coordinateTransformations": [{"type": "scale", "scale": [0.5, 0.2, 0.2]}]}]
    root.attrs["multiscales"] = [{"version": "0.4", "name": "cell", "axes": axes, "datasets": datasets}]
    return path


def _label_map(folder: Path) -> Path:
    """A segmentation in millimetres: three labelled regions, written by nibabel."""
    import nibabel

    labels = np.zeros((24, 20, 16), np.int16)
    labels[4:12, 4:14, 3:12] = 1
    labels[12:20, 6:16, 4:13] = 2
    labels[8:16, 2:8, 6:10] = 5
    image = nibabel.Nifti1Image(labels, np.diag([1.5, 1.5, 2.0, 1.0]))
    image.header.set_xyzt_units("mm")
    path = folder / "labels.nii.gz"
    nibabel.save(image, path)
    return path


# name: (the file, written where needed; import-grid's options beyond the defaults)
GALLERY = {
    "nifti_mri": (lambda d: _nibabel("anatomical.nii"), ()),
    "nifti_4d_step": (lambda d: _nibabel("example4d.nii.gz"), ("--time-step", "1")),
    "mgz": (lambda d: _nibabel("test.mgz"), ()),
    "minc": (lambda d: _nibabel("small.mnc"), ()),
    "afni": (lambda d: _nibabel("scaled+tlrc.HEAD"), ()),
    "dicom_rt_dose": (lambda d: _pydicom("rtdose.dcm"), ()),
    "mrc_map": (_mrc_map, ()),
    "ome_zarr": (_ome_zarr, ()),
    "label_map": (_label_map, ("--labels",)),
}


def _open(blend: Path, size=SIZE):
    import bpy

    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    return scene


def _engine_box_filtered(addon, scene):
    """F12 with the VolViz engine, SUPERSAMPLE^2 rays a pixel averaged: the box Cycles integrates."""
    scene.render.resolution_percentage = 100 * SUPERSAMPLE
    fine = addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3]
    scene.render.resolution_percentage = 100
    h, w = fine.shape[0] // SUPERSAMPLE, fine.shape[1] // SUPERSAMPLE
    return fine.reshape(h, SUPERSAMPLE, w, SUPERSAMPLE, 3).mean(axis=(1, 3))


def volume_bias(image, truth, world):
    """(mean of image - mean of truth) / mean of (truth - world) over the pixels where the truth
    shows the volume (differs from the world colour)."""
    shown = np.abs(truth - world).max(axis=-1) > 1e-3
    assert shown.sum() > 0.05 * shown.size, "the framed volume must fill part of the view"
    return float((image[shown] - truth[shown]).mean() / np.abs(truth[shown] - world).mean())


@pytest.fixture(scope="module")
def gallery_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gallery")
    return {name: (make(folder), options) for name, (make, options) in GALLERY.items()}


@pytest.mark.parametrize("name", list(GALLERY))
def test_a_real_file_renders_as_saved_the_same_in_every_engine(addon, gpu_info, gallery_files, name, tmp_path):
    main = addon.cli.command_line.main
    path, options = gallery_files[name]
    blend = tmp_path / f"{name}.blend"
    vdb = tmp_path / f"{name}.vdb"
    assert main(["import-grid", str(path), "--out", str(vdb), "--blend", str(blend), *options]) == 0
    # volviz check at its default power (1 %): PASS is 0, FAIL or INCONCLUSIVE 1.
    check = ["check", str(blend), "--resolution", *map(str, SIZE), "--out", str(tmp_path / "check"), "--keep-runs"]
    status = main([*check, "--json"])
    report = json.loads((tmp_path / "check" / "report.json").read_text())
    assert status == 0 and report["verdict"] == "PASS", {k: report[k] for k in ("verdict", "noise_test", "runs")}
    assert report["detectable_bias"] <= 0.01

    # F12 in the VolViz engine against the check's own independent Cycles runs.
    read_image = addon.addon.bridge.image_files.read_image
    cycles_runs = np.array([read_image(Path(p))[..., :3] for p in report["run_images"]["cycles"]])
    scene = _open(blend)
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    engine = _engine_box_filtered(addon, scene)
    result = addon.reference.noise_statistics.compare_to_deterministic(
        cycles_runs, engine, samples_per_pixel=report["spp"]
    )
    assert result.passed, result.as_dict()
    eevee = addon.addon.bridge.eevee_render
    eevee.configure_eevee(scene, eevee.EeveeSettings(samples=16))
    assert abs(volume_bias(eevee.render_eevee(scene)[..., :3], engine, world)) <= EEVEE_VOLUME_BIAS


def _cycles_runs(addon, scene, runs, spp):
    from volviz.core.effects import Effects

    cycles = addon.addon.bridge.cycles_render
    effects = Effects.for_medium(albedo=0.0, emission=True, environment=True)
    images = []
    for seed in range(runs):
        cycles.configure_cycles(scene, effects, cycles.CyclesSettings(samples=spp, seed=seed))
        images.append(cycles.render_cycles(scene)[..., :3])
    return np.array(images)


JOURNEYS = ("nifti_mri", "dicom_rt_dose", "ome_zarr")


@pytest.mark.parametrize("name", JOURNEYS)
def test_an_import_through_the_dialog_saved_and_reopened_renders_the_same_in_f12(
    addon, scene, gpu_info, gallery_files, name, tmp_path
):
    """File > Import > VolViz with the dialog's defaults (the same operator the menu runs),
    saved, reopened; F12 with the VolViz engine (``bpy.ops.render.render``) against Cycles."""
    import bpy

    path, options = gallery_files[name]
    assert not options
    assert bpy.ops.volviz.import_grid(filepath=str(path), output=str(tmp_path / f"{name}.vdb")) == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.volviz.style == "emission" and obj.type == "VOLUME"
    blend = tmp_path / f"{name}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    scene = _open(blend)
    scene.render.engine = addon.addon.bridge.render_setup.PREVIEW_ENGINE_ID
    scene.render.film_transparent = False
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    scene.render.resolution_percentage = 100 * SUPERSAMPLE
    fine = addon.addon.bridge.frame_output.render_still(scene)[..., :3]  # F12, as the user presses it
    scene.render.resolution_percentage = 100
    h, w = fine.shape[0] // SUPERSAMPLE, fine.shape[1] // SUPERSAMPLE
    engine = fine.reshape(h, SUPERSAMPLE, w, SUPERSAMPLE, 3).mean(axis=(1, 3))
    assert np.abs(engine - world).max() > 0.02, "F12 shows the volume"
    result = addon.reference.noise_statistics.compare_to_deterministic(
        _cycles_runs(addon, scene, CYCLES_RUNS, CYCLES_SPP), engine, samples_per_pixel=CYCLES_SPP
    )
    assert result.passed, result.as_dict()


PRESET_SIZE = (48, 36)


@pytest.fixture(scope="module")
def mri_scene(addon, gpu_info, gallery_files, tmp_path_factory):
    folder = tmp_path_factory.mktemp("presets")
    path, _ = gallery_files["nifti_mri"]
    blend = folder / "mri.blend"
    assert (
        addon.cli.command_line.main(["import-grid", str(path), "--out", str(folder / "mri.vdb"), "--blend", str(blend)])
        == 0
    )
    return blend


@pytest.mark.parametrize("preset", ["grey_ramp", "viridis", "turbo", "rdbu", "ct_skin_bone", "mri"])
def test_every_preset_on_a_real_mri_renders_the_same_in_every_engine(addon, mri_scene, preset):
    """nibabel's MRI in each kind of preset (256-point colour maps through the LUT image, the
    few-point CT and MRI ramps, a diverging map) over a range narrower than the data (30 % to
    60 % of it), so that each image holds values below, inside and beyond the preset's range:
    F12 in the VolViz engine against Cycles within noise, EEVEE within its bias. (The gallery
    above renders each file over its preset's own range.)"""
    scene = _open(mri_scene, PRESET_SIZE)
    obj = volviz_volumes(scene)[0]
    obj.volviz.preset = preset
    lo, hi = obj.volviz.data_min, obj.volviz.data_max
    obj.volviz.value_min, obj.volviz.value_max = lo + 0.3 * (hi - lo), lo + 0.6 * (hi - lo)
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    engine = _engine_box_filtered(addon, scene)
    result = addon.reference.noise_statistics.compare_to_deterministic(
        _cycles_runs(addon, scene, runs=3, spp=16), engine, samples_per_pixel=16
    )
    assert result.passed, result.as_dict()
    eevee = addon.addon.bridge.eevee_render
    eevee.configure_eevee(scene, eevee.EeveeSettings(samples=8))
    bound = EEVEE_STEEP_TF_BIAS if preset == "ct_skin_bone" else EEVEE_VOLUME_BIAS
    assert abs(volume_bias(eevee.render_eevee(scene)[..., :3], engine, world)) <= bound


def test_the_mri_check_on_the_reported_commands_passes(addon, gpu_info, tmp_path):
    """The case that found the faces' bias, as it was run: nibabel's anatomical.nii through
    ``import-grid --look none``, checked at 96x72 with 64 spp and 3 runs. Cycles was 9.4 %
    darker (the faces faded), then +0.23 % (Cycles' placement, 0.4 of a 2 mm voxel)."""
    main = addon.cli.command_line.main
    blend = tmp_path / "a.blend"
    path = _nibabel("anatomical.nii")
    assert (
        main(["import-grid", str(path), "--out", str(tmp_path / "a.vdb"), "--blend", str(blend), "--look", "none"]) == 0
    )
    check = ["check", str(blend), "--spp", "64", "--runs", "3", "--resolution", "96", "72", "--detect", "0"]
    status = main([*check, "--out", str(tmp_path / "check"), "--json"])
    report = json.loads((tmp_path / "check" / "report.json").read_text())
    assert status == 0 and report["verdict"] == "PASS", {k: report[k] for k in ("verdict", "noise_test", "runs")}
    assert report["detectable_bias"] < GALLERY_DETECTABLE_BIAS  # the power to see a 1 % bias, in those 3 runs
