"""OME-Zarr images (NGFF 0.4 on Zarr v2, NGFF 0.5 on Zarr v3) written with the zarr package:
levels, channels, time, physical placement, the library's own read as the oracle, and bad
input refused naming the file."""

import json
import shutil

import numpy as np
import pytest
from test_readers_formats import _marked_voxel_world, assert_names

from tolerances import FLOAT64_ROUNDING_REL
from volviz.core.errors import VolVizError
from volviz.core.readers import format_for, grid_time_steps, read_grid
from volviz.core.readers.ome_zarr import levels_of
from volviz_objects import volviz_volumes

# (T, C, Z, Y, X); one voxel marked per (t, c): value 10 t + c + 1 at z 3, row 5, column 7.
SHAPE = (3, 2, 6, 16, 20)
SCALE = (1.0, 1.0, 2.0, 0.5, 0.25)  # micrometres for z, y, x
TRANSLATION = (0.0, 0.0, 4.0, -1.0, 10.0)


def _marked():
    image = np.zeros(SHAPE, np.uint16)
    for t in range(SHAPE[0]):
        for c in range(SHAPE[1]):
            image[t, c, 3, 5, 7] = 10 * t + c + 1
    return image


def write_ngff_04(path, image=None, chunks=(1, 1, 3, 8, 10)):
    """An NGFF 0.4 image (Zarr v2): tczyx in micrometres, levels 0 and 1 (x, y, z halved),
    channels labelled DAPI and GFP, stored in ``chunks``."""
    import zarr

    image = _marked() if image is None else image
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    coarse = image[:, :, ::2, ::2, ::2]
    for level, data in enumerate((image, coarse)):
        array = root.create_array(str(level), shape=data.shape, chunks=chunks, dtype=data.dtype)
        array[:] = data
    axes = [{"name": "t", "type": "time", "unit": "second"}, {"name": "c", "type": "channel"}] + [
        {"name": n, "type": "space", "unit": "micrometer"} for n in "zyx"
    ]
    datasets = [
        {
            "path": str(level),
            "coordinateTransformations": [
                {"type": "scale", "scale": [s * (2**level if k >= 2 else 1) for k, s in enumerate(SCALE)]},
                {"type": "translation", "translation": list(TRANSLATION)},
            ],
        }
        for level in range(2)
    ]
    root.attrs["multiscales"] = [{"version": "0.4", "name": "tissue", "axes": axes, "datasets": datasets}]
    root.attrs["omero"] = {"channels": [{"label": "DAPI"}, {"label": "GFP"}]}
    return path


def test_ngff_04_channels_time_and_physical_placement(tmp_path):
    # Each channel of time step 1 is one Volume named by its label, holding zarr's own read of
    # that (t, c) block (rows upwards), with the marked voxel where the scale and translation
    # put it in metres.
    import zarr

    path = write_ngff_04(tmp_path / "tissue.ome.zarr")
    assert format_for(path).name == "ome_zarr"
    assert grid_time_steps(path) == 3 and levels_of(path) == [SHAPE, (3, 2, 3, 8, 10)]
    volumes = read_grid(path, time_step=1)
    assert [v.field_name for v in volumes] == ["tissue_DAPI", "tissue_GFP"]
    oracle = zarr.open_group(str(path), mode="r")["0"]
    for c, volume in enumerate(volumes):
        assert (volume.time_step, volume.time_steps, volume.length_unit) == (1, 3, "micrometer")
        expected = np.asarray(oracle[1, c], np.float32).transpose(2, 1, 0)[:, ::-1, :]
        np.testing.assert_array_equal(volume.data, expected)
        where, value = _marked_voxel_world(volume)
        assert value == 10 + c + 1
        rows = SHAPE[3]
        np.testing.assert_allclose(
            where,
            [(10.0 + 7 * 0.25) * 1e-6, (-1.0 + (rows - 1 - 5) * 0.5) * 1e-6, (4.0 + 3 * 2.0) * 1e-6],
            rtol=FLOAT64_ROUNDING_REL,
        )


def test_a_coarser_level_has_its_own_scale(tmp_path):
    path = write_ngff_04(tmp_path / "tissue.ome.zarr")
    fine, coarse = read_grid(path)[0], read_grid(path, level=1)[0]
    assert fine.shape == (20, 16, 6) and coarse.shape == (10, 8, 3)
    np.testing.assert_allclose(
        np.asarray(coarse.voxel_size) / np.asarray(fine.voxel_size), 2.0, rtol=FLOAT64_ROUNDING_REL
    )
    # The boxes start at the same translation (the coarse rows are mirrored within their own box).
    np.testing.assert_allclose(coarse.index_to_world[:3, 3], fine.index_to_world[:3, 3], rtol=FLOAT64_ROUNDING_REL)


def test_ngff_05_on_zarr_v3_in_nanometres(tmp_path):
    # NGFF 0.5 keeps its metadata under "ome" in zarr.json; zyx only: one Volume. The level's
    # scale then translation, then the multiscale's own scale over both.
    import zarr

    path = tmp_path / "em.zarr"
    data = np.arange(4 * 5 * 6, dtype=np.float32).reshape(4, 5, 6)
    root = zarr.open_group(str(path), mode="w", zarr_format=3)
    root.create_array("s0", shape=data.shape, chunks=(2, 5, 3), dtype=data.dtype)[:] = data
    axes = [{"name": n, "type": "space", "unit": "nanometer"} for n in "zyx"]
    level = [{"type": "scale", "scale": [3, 2, 1]}, {"type": "translation", "translation": [5, 6, 7]}]
    outer = [{"type": "scale", "scale": [2, 2, 2]}]
    dataset = {"path": "s0", "coordinateTransformations": level}
    root.attrs["ome"] = {
        "version": "0.5",
        "multiscales": [{"axes": axes, "datasets": [dataset], "coordinateTransformations": outer}],
    }
    (volume,) = read_grid(path)
    assert volume.field_name == "em"
    np.testing.assert_array_equal(volume.data, data.transpose(2, 1, 0)[:, ::-1, :])
    np.testing.assert_allclose(volume.voxel_size, (2e-9, 4e-9, 6e-9), rtol=FLOAT64_ROUNDING_REL)
    np.testing.assert_allclose(volume.index_to_world[:3, 3], (14e-9, 12e-9, 10e-9), rtol=FLOAT64_ROUNDING_REL)


def test_bad_ome_zarr_is_refused_naming_the_file(tmp_path):
    path = write_ngff_04(tmp_path / "tissue.ome.zarr")
    with pytest.raises(
        VolVizError, match=r"has no level 2 \(levels 0: \(3, 2, 6, 16, 20\), 1: \(3, 2, 3, 8, 10\)\)"
    ) as err:
        read_grid(path, level=2)
    assert_names(err, path)
    with pytest.raises(VolVizError, match="time step 3 is out of range"):
        read_grid(path, time_step=3)
    # A damaged chunk: the codec's failure, named.
    chunk = path / "0" / "1.0.1.0.0"  # Zarr v2 chunk keys: t.c.z.y.x, the marked voxel of t 1, c 0
    chunk.write_bytes(b"\x00garbage" * 3)
    with pytest.raises(VolVizError, match="unreadable OME-Zarr data") as err:
        read_grid(path, time_step=1)
    assert_names(err, path)
    # A 2D image, a group without multiscales, a bad scale.
    flat = write_ngff_04(tmp_path / "flat.ome.zarr")
    attrs = json.loads((flat / ".zattrs").read_text())
    attrs["multiscales"][0]["axes"][2]["type"] = "custom"
    (flat / ".zattrs").write_text(json.dumps(attrs))
    with pytest.raises(VolVizError, match="expected three space axes"):
        read_grid(flat)
    (flat / ".zattrs").write_text(json.dumps({}))
    with pytest.raises(VolVizError, match="without OME 'multiscales'"):
        read_grid(flat)
    shutil.rmtree(flat)
    flat = write_ngff_04(tmp_path / "flat.ome.zarr")
    attrs = json.loads((flat / ".zattrs").read_text())
    attrs["multiscales"][0]["datasets"][0]["coordinateTransformations"][0]["scale"][4] = -1
    (flat / ".zattrs").write_text(json.dumps(attrs))
    with pytest.raises(VolVizError, match="scale must be finite"):
        read_grid(flat)


def test_info_lists_levels_and_import_grid_reads_one(volviz, tmp_path):
    path = write_ngff_04(tmp_path / "tissue.ome.zarr")
    info = json.loads(volviz("info", path, "--time-step", "2", "--json").stdout.strip().splitlines()[-1])
    assert info["levels"] == [list(SHAPE), [3, 2, 3, 8, 10]]
    assert [g["name"] for g in info["grids"]] == ["tissue_DAPI", "tissue_GFP"]
    assert [g["max"] for g in info["grids"]] == [21.0, 22.0]
    done = volviz("import-grid", path, "--level", "1", "--out", tmp_path / "t.vdb", "--json")
    grids = json.loads(done.stdout.strip().splitlines()[-1])["grids"]
    assert [g["shape"] for g in grids] == [[10, 8, 3]] * 2


def test_file_import_of_an_ome_zarr_metadata_file_imports_its_level(addon, scene, tmp_path):
    # File > Import > VolViz > OME-Zarr with the image's .zattrs picked (its folder is the
    # image) and Level 1: a Volume object per channel, at the coarse level's shape; a level
    # the image lacks is an error report that leaves the scene as it was.
    import bpy

    path = write_ngff_04(tmp_path / "tissue.ome.zarr", _marked() + 1)  # no zero voxel: the VDB's box is the grid
    assert bpy.ops.volviz.import_ome_zarr(filepath=str(path / ".zattrs"), level=1, frame_camera=False) == {"FINISHED"}
    objects = volviz_volumes(scene)
    assert sorted(o.volviz.field_name for o in objects) == ["tissue_DAPI", "tissue_GFP"]
    shown = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(objects[0].data.filepath))[0]
    assert shown.shape == (10, 8, 3)  # the coarse level
    before = len(bpy.data.objects)
    with pytest.raises(RuntimeError, match="has no level 4"):
        bpy.ops.volviz.import_ome_zarr(filepath=str(path) + "/", level=4, frame_camera=False)
    assert len(bpy.data.objects) == before


def test_ngff_03_axes_as_names_and_no_transformations(tmp_path):
    # Before NGFF 0.4 the axes are bare names and there are no coordinate transformations:
    # the voxels are the file's units (taken as metres, voxel size 1), the channel axis by name.
    import zarr

    path = tmp_path / "old.zarr"
    data = np.arange(2 * 3 * 4 * 5, dtype=np.uint8).reshape(2, 3, 4, 5)  # c, z, y, x
    root = zarr.open_group(str(path), mode="w", zarr_format=2)
    root.create_array("0", shape=data.shape, chunks=data.shape, dtype=data.dtype)[:] = data
    root.attrs["multiscales"] = [{"version": "0.3", "axes": ["c", "z", "y", "x"], "datasets": [{"path": "0"}]}]
    volumes = read_grid(path)
    assert [v.field_name for v in volumes] == ["old_c0", "old_c1"]
    for c, volume in enumerate(volumes):
        np.testing.assert_array_equal(volume.data, data[c].transpose(2, 1, 0)[:, ::-1, :])
        np.testing.assert_allclose(volume.voxel_size, (1.0, 1.0, 1.0))
