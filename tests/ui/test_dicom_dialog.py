"""File > Import > VolViz > DICOM Series on a folder of two series: the dialog lists them
(UID, modality, description, slice count, as ``volviz info`` does) and imports the one
picked; without a pick the folder is refused naming both, and the scene stays as it was."""

import numpy as np
import pytest
from test_readers_formats import dicom_slices, marked_grid, write_dicom_series


def test_the_dicom_dialog_lists_the_series_and_imports_the_one_picked(addon, scene, tmp_path):
    import bpy

    grid = marked_grid("int16")
    ct = write_dicom_series(tmp_path / "d", dicom_slices(grid, [(0, 0, k) for k in range(3)]))
    write_dicom_series(
        tmp_path / "d",
        dicom_slices(grid[:, :, :2] * 2, [(0, 0, k) for k in range(2)]),
        modality="MR",
        names=["MR0.dcm", "MR1.dcm"],
    )
    listed = addon.core.readers.dicom_series.dicom_series_in(tmp_path / "d")
    mr = next(s for s in listed if s.modality == "MR")

    class Dialog:
        filepath = str(tmp_path / "d") + "/"

    items = addon.operators.import_grid._series_items(Dialog(), bpy.context)
    assert {uid for uid, *_ in items[1:]} == {s.uid for s in listed}
    assert any("MR" in label and "(2 slices)" in label for _, label, _ in items)
    before = set(bpy.data.objects.keys())
    with pytest.raises(RuntimeError, match="holds 2 DICOM series"):
        bpy.ops.volviz.import_dicom(filepath=str(tmp_path / "d") + "/")
    assert set(bpy.data.objects.keys()) == before
    # Picking the MR series from a CT file's folder imports the MR series.
    assert bpy.ops.volviz.import_dicom(filepath=str(ct[0]), series_uid=mr.uid) == {"FINISHED"}
    obj = bpy.context.active_object
    volume = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath))[0]
    assert volume.data.shape[2] == 2 and obj.volviz.field_name != "HU"
    np.testing.assert_allclose(volume.data.max(), 2 * grid[:, :, :2].max())
