"""The ./volviz command line, run as a user would (a subprocess through the installed extension)."""

import json
from pathlib import Path

import numpy as np
import pytest

from tolerances import FLOAT64_ROUNDING_REL, VDB_AFFINE_ABS

ROOT = Path(__file__).resolve().parents[2]


def _last_json(done):
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_info_reports_grid_stats(volviz, tmp_path):
    data = np.arange(60, dtype=np.float32).reshape(3, 4, 5) - 10.0
    np.save(tmp_path / "g.npy", data)
    out = _last_json(volviz("info", tmp_path / "g.npy", "--voxel-size", "0.5", "--json"))
    (grid,) = out["grids"]
    assert grid["shape"] == [3, 4, 5] and grid["voxel_size"] == [0.5, 0.5, 0.5]
    assert (grid["min"], grid["max"], grid["sum"]) == (-10.0, 49.0, float(data.sum()))
    assert grid["active_voxels"] == 59
    assert "read" in out["timings"]


def test_import_grid_writes_a_vdb_that_reads_back_the_same(volviz, tmp_path):
    rng = np.random.default_rng(1)
    data = rng.uniform(0.5, 3.0, size=(6, 5, 4)).astype(np.float32)
    np.save(tmp_path / "g.npy", data)
    imported = _last_json(
        volviz(
            "import-grid",
            tmp_path / "g.npy",
            "--out",
            tmp_path / "g.vdb",
            "--voxel-size",
            "0.1",
            "0.2",
            "0.3",
            "--origin",
            "1",
            "2",
            "3",
            "--json",
        )
    )
    info = _last_json(volviz("info", tmp_path / "g.vdb", "--json"))
    a, b = imported["grids"][0], info["grids"][0]
    assert a["shape"] == b["shape"] == [6, 5, 4]
    np.testing.assert_allclose(
        b["index_to_world"], [[0.1, 0, 0, 1], [0, 0.2, 0, 2], [0, 0, 0.3, 3], [0, 0, 0, 1]], atol=VDB_AFFINE_ABS
    )
    assert b["sum"] == pytest.approx(float(data.sum(dtype=np.float64)), rel=FLOAT64_ROUNDING_REL)
    assert (b["min"], b["max"]) == (float(data.min()), float(data.max()))


def test_bad_input_exits_2_naming_the_file(volviz, tmp_path):
    np.save(tmp_path / "flat.npy", np.zeros((4, 4)))
    done = volviz("import-grid", tmp_path / "flat.npy", "--out", tmp_path / "flat.vdb", "--json", expect=2)
    assert str(tmp_path / "flat.npy") in done.stderr and "expected a 3D array" in done.stderr
    assert "error" in _last_json(done)
    assert not (tmp_path / "flat.vdb").exists()


def test_preview_renders_a_png(volviz, tmp_path):
    data = np.zeros((8, 8, 8), np.float32)
    data[2:6, 2:6, 2:6] = 1.0
    np.save(tmp_path / "cube.npy", data)
    volviz("import-grid", tmp_path / "cube.npy", "--out", tmp_path / "cube.vdb", "--voxel-size", "0.1")
    out = _last_json(
        volviz(
            "preview", tmp_path / "cube.vdb", "--out", tmp_path / "p.png", "--width", "64", "--height", "48", "--json"
        )
    )
    assert (tmp_path / "p.png").stat().st_size > 100
    assert 0.0 < out["image"]["mean_alpha"] < 1.0
    assert out["gpu"]["backend"] == "OPENGL"


def test_a_tf_file_made_by_the_cli_drives_the_import(volviz, tmp_path):
    made = _last_json(
        volviz(
            "tf", "cool_to_warm", "--range", "0", "5", "--max-extinction", "3", "--out", tmp_path / "tf.json", "--json"
        )
    )
    np.save(tmp_path / "g.npy", np.arange(27, dtype=np.int16).reshape(3, 3, 3))
    out = _last_json(
        volviz("import-grid", tmp_path / "g.npy", "--out", tmp_path / "g.vdb", "--tf", tmp_path / "tf.json", "--json")
    )
    assert out["transfer_functions"] == [made["transfer_function"]]


def test_nonfinite_values_are_masked_when_asked(volviz, tmp_path):
    data = np.ones((4, 4, 4), np.float32)
    data[1, 2, 3] = np.nan
    data[0, 0, 0] = np.inf
    np.save(tmp_path / "n.npy", data)
    refused = volviz("info", tmp_path / "n.npy", "--json", expect=2)
    assert "not finite" in refused.stderr
    (grid,) = _last_json(volviz("info", tmp_path / "n.npy", "--nonfinite", "mask", "--json"))["grids"]
    assert grid["masked_voxels"] == 2 and grid["sum"] == 62.0 and grid["active_voxels"] == 62


def _read_exr(path):
    import bpy

    image = bpy.data.images.load(str(path))
    try:
        w, h = image.size
        pixels = np.empty(w * h * 4, np.float32)
        image.pixels.foreach_get(pixels)
    finally:
        bpy.data.images.remove(image)
    return pixels.reshape(h, w, 4)[::-1]


def test_preview_with_a_given_camera_writes_a_linear_exr_matching_the_reference(volviz, addon, tmp_path):
    from tolerances import PREVIEW_VS_REFERENCE_MAX
    from volviz.core import analytic_fields, raymarch_reference
    from volviz.core.camera import Camera
    from volviz.core.transfer_function import TransferFunction

    field = analytic_fields.gaussian_blobs((20, 20, 20), size=2.0)
    np.save(tmp_path / "b.npy", field.data)
    volviz(
        "import-grid",
        tmp_path / "b.npy",
        "--out",
        tmp_path / "b.vdb",
        "--voxel-size",
        str(field.voxel_size[0]),
        "--origin",
        *map(str, field.index_to_world[:3, 3]),
    )
    volviz("tf", "cool_to_warm", "--range", "0", "1", "--max-extinction", "5", "--out", tmp_path / "tf.json")
    out = _last_json(
        volviz(
            "preview",
            tmp_path / "b.vdb",
            "--out",
            tmp_path / "p.exr",
            "--width",
            "40",
            "--height",
            "32",
            "--eye",
            "2.5,-2,1.2",
            "--target",
            "0.1,0,0",
            "--fov",
            "45",
            "--step",
            "8",
            "--tf",
            tmp_path / "tf.json",
            "--json",
        )
    )
    image = _read_exr(tmp_path / "p.exr")
    cam = Camera(np.array(out["camera"]["camera_to_world"]), np.array(out["camera"]["projection"]), 40, 32)
    tf = TransferFunction.from_json(tmp_path / "tf.json")
    # The VDB holds only the active (non-zero) voxels: read the same cropped volume back.
    (volume,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "b.vdb")
    reference = raymarch_reference.integrate_emission_absorption(volume, tf, cam, max_step=0.01)
    assert reference[..., 3].max() > 0.3
    assert np.abs(image - reference).max() < PREVIEW_VS_REFERENCE_MAX


@pytest.mark.parametrize("mode", ["mip", "iso", "dvt"])
def test_preview_modes_from_the_command_line(volviz, tmp_path, mode):
    data = np.zeros((12, 12, 12), np.float32)
    data[3:9, 3:9, 3:9] = 1.0
    np.save(tmp_path / "c.npy", data)
    volviz("import-grid", tmp_path / "c.npy", "--out", tmp_path / "c.vdb", "--voxel-size", "0.1")
    out = _last_json(
        volviz(
            "preview",
            tmp_path / "c.vdb",
            "--out",
            tmp_path / f"{mode}.png",
            "--mode",
            mode,
            "--ortho",
            "2",
            "--iso",
            "0.5",
            "--width",
            "32",
            "--height",
            "32",
            "--json",
        )
    )
    assert out["inputs"]["mode"] == mode and (tmp_path / f"{mode}.png").is_file()
    assert 0 < out["image"]["mean_alpha"] < 1


def test_info_lists_the_series_of_a_dicom_folder_and_import_takes_one(volviz, tmp_path):
    from test_readers_formats import dicom_slices, marked_grid, write_dicom_series

    grid = marked_grid("int16")
    mr_grid = marked_grid("int16", shape=(*grid.shape[:2], 4))
    write_dicom_series(tmp_path / "d", dicom_slices(grid, [(0, 0, k) for k in range(3)]))
    write_dicom_series(
        tmp_path / "d",
        dicom_slices(mr_grid, [(0, 0, k) for k in range(4)]),
        modality="MR",
        names=["MR0.dcm", "MR1.dcm", "MR2.dcm", "MR3.dcm"],
    )
    listed = _last_json(volviz("info", tmp_path / "d", "--json"))
    assert sorted((s["modality"], s["slices"]) for s in listed["series"]) == [("CT", 3), ("MR", 4)]
    failed = volviz("import-grid", tmp_path / "d", "--out", tmp_path / "d.vdb", expect=2)
    assert "--series-uid" in failed.stderr and all(s["uid"] in failed.stderr for s in listed["series"])
    mr = next(s["uid"] for s in listed["series"] if s["modality"] == "MR")
    imported = _last_json(
        volviz("import-grid", tmp_path / "d", "--series-uid", mr, "--out", tmp_path / "d.vdb", "--json")
    )
    assert imported["grids"][0]["shape"][2] == 4 and imported["grids"][0]["file_length_unit"] == "mm"


def test_an_error_no_reader_checked_still_exits_2_naming_the_file(addon, tmp_path, monkeypatch, capsys):
    """The command line's last net: a library error that no reader turned into a VolVizError
    (simulated here inside the grid reader) gives status 2 and a message naming the input,
    not a traceback and status 1."""
    np.save(tmp_path / "g.npy", np.zeros((2, 2, 2), np.float32))

    def broken(*args, **kwargs):
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(addon.api.reading, "read_volumes", broken)
    status = addon.cli.command_line.main(["info", str(tmp_path / "g.npy")])
    said = capsys.readouterr().err
    assert status == 2
    assert f"{tmp_path / 'g.npy'}: unexpected ZeroDivisionError: division by zero" in said and "Traceback" not in said


def test_a_file_name_that_is_not_utf8_imports_under_a_readable_name(volviz, tmp_path):
    """Such a name reaches Python with surrogate escapes; the field, object and output names
    take U+FFFD for the bad byte (OpenVDB and Blender refused them: a TypeError)."""
    import os

    name = os.fsdecode(b"scan\xff.npy")
    np.save(tmp_path / name, np.ones((3, 3, 3), np.float32))
    out = _last_json(volviz("import-grid", tmp_path / name, "--out", tmp_path, "--json"))
    assert out["outputs"]["objects"] == ["scan\ufffd"]
    assert Path(out["outputs"]["vdb"]) == tmp_path / "scan\ufffd.vdb" and (tmp_path / "scan\ufffd.vdb").is_file()
    report = _last_json(volviz("info", tmp_path / "scan\ufffd.vdb", "--json"))
    assert report["grids"][0]["name"] == "scan\ufffd"


def test_every_subcommands_help_answers(addon, capsys):
    """``volviz SUBCOMMAND --help`` prints its options for every subcommand (a help text with
    a bare % made argparse raise instead: resample-sph's quality presets)."""
    import argparse

    parser = addon.cli.command_line.build_parser()
    (commands,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert len(commands.choices) > 10
    for name in commands.choices:
        with pytest.raises(SystemExit) as stop:
            parser.parse_args([name, "--help"])
        assert stop.value.code == 0, name
        assert f"usage: volviz {name}" in capsys.readouterr().out, name
