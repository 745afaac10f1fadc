"""The OpenVDB file header and grid descriptors, read without bpy (core/readers/vdb_header.py)
and checked before OpenVDB reads a file: OpenVDB read a .vdb missing its last byte as
a grid of wrong values and said nothing. The files are written by Blender's own openvdb (the
``addon`` fixture's ``openvdb_module``), then cut by hand."""

import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.readers import vdb_header


def _two_grids(vdb, path):
    density = vdb.FloatGrid()
    density.copyFromArray(np.arange(60, dtype=np.float32).reshape(3, 4, 5) + 1.0)
    density.name = "density"
    density["units"] = "kg/m^3"
    temperature = vdb.FloatGrid()
    temperature.copyFromArray(np.full((2, 2, 2), 300.0, np.float32))
    temperature.name = "temperature"
    vdb.write(str(path), grids=[density, temperature], metadata={"creator": "VolViz test", "frame": 3})
    return path


def test_the_header_and_descriptors_of_a_vdb_openvdb_wrote_are_read(addon, tmp_path):
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    path = _two_grids(vdb, tmp_path / "two.vdb")
    header = vdb_header.read_vdb_header(path)
    assert header.file_version == vdb.FILE_FORMAT_VERSION
    assert header.library_version == tuple(vdb.LIBRARY_VERSION[:2])
    assert header.has_grid_offsets and len(header.uuid) == 36
    assert header.metadata == {"creator": "string", "frame": "int32"}
    assert [g.name for g in header.grids] == ["density", "temperature"]
    assert all(g.type.startswith("Tree_float_5_4_3") and g.instance_parent == "" for g in header.grids)
    first, second = header.grids
    assert first.grid_position < first.block_position < first.end_position <= second.grid_position
    assert second.end_position == path.stat().st_size


def test_a_vdb_cut_anywhere_is_refused_naming_what_is_cut(addon, tmp_path):
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    whole = _two_grids(vdb, tmp_path / "two.vdb").read_bytes()
    header = vdb_header.read_vdb_header(tmp_path / "two.vdb")
    first, second = header.grids
    cuts = {
        0: "magic",
        4: "magic",
        10: "file version",
        18: "library version",
        30: "UUID",
        first.grid_position - 30: "descriptor",
        first.grid_position + 10: "grid 'density'",
        first.block_position + 1: "grid 'density'",
        second.grid_position + 100: "grid 'temperature'",
        len(whole) - 1: "grid 'temperature'",
    }
    for cut, named in cuts.items():
        (tmp_path / "cut.vdb").write_bytes(whole[:cut])
        with pytest.raises(VolVizError, match=named) as err:
            vdb_header.check_vdb_file(tmp_path / "cut.vdb")
        assert "cut.vdb" in str(err.value), cut
    # OpenVDB itself reads the file missing its last byte; VolViz's reader refuses it.
    (tmp_path / "cut.vdb").write_bytes(whole[:-1])
    with pytest.raises(addon.core.errors.VolVizError, match=r"temperature.*ends at byte \d+.*holds \d+"):
        addon.addon.bridge.vdb_read.read_vdb(tmp_path / "cut.vdb")


def test_a_descriptor_that_lies_is_refused(addon, tmp_path):
    import struct

    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    whole = bytearray(_two_grids(vdb, tmp_path / "two.vdb").read_bytes())
    header = vdb_header.read_vdb_header(tmp_path / "two.vdb")
    at = header.grids[0].grid_position - 24  # its grid, block and end positions
    for offset, value, named in (
        (16, header.grids[0].block_position - 1, "density"),  # its end before its blocks
        (16, -5, "density"),  # a negative end
        (16, 1 << 40, "density"),  # an end past the file
        (0, 0, "density"),  # its grid at byte 0, before its own descriptor
    ):
        poked = bytearray(whole)
        struct.pack_into("<q", poked, at + offset, value)
        (tmp_path / "lie.vdb").write_bytes(bytes(poked))
        with pytest.raises(VolVizError, match=named):
            vdb_header.check_vdb_file(tmp_path / "lie.vdb")
    poked = bytearray(whole)
    struct.pack_into("<i", poked, header.grids[0].descriptor_position - 4, 1 << 30)  # the grid count
    (tmp_path / "lie.vdb").write_bytes(bytes(poked))
    with pytest.raises(VolVizError, match="grid count"):
        vdb_header.check_vdb_file(tmp_path / "lie.vdb")


def test_every_kind_of_vdb_the_suite_writes_passes_the_check_and_reads(addon, tmp_path):
    # What the suite's tests write: VolViz's own writer (one field, fields with holes and
    # their inside grids, magnified micrometre voxels), and openvdb directly (several grid
    # types, instanced trees, half floats, empty grids, file metadata, no grids at all).
    from volviz.core.volume import Volume

    vdb_read = addon.addon.bridge.vdb_read
    vdb_write = addon.addon.bridge.vdb_write
    vdb_format = addon.addon.bridge.vdb_format
    vdb = vdb_format.openvdb_module()
    data = np.linspace(0.0, 2.0, 6 * 5 * 4, dtype=np.float32).reshape(6, 5, 4)
    active = data > 0.5
    written = [
        vdb_write.write_vdb(tmp_path / "one.vdb", [Volume(data, np.eye(4), "density")]),
        vdb_write.write_vdb(
            tmp_path / "holes.vdb",
            [Volume(data, np.eye(4), "a", active=active), Volume(data * 2, np.eye(4), "b", active=active)],
        ),
        vdb_write.write_vdb(
            tmp_path / "tiny.vdb",
            [addon.core.vdb_placement.magnified_for_vdb(Volume(data, np.diag([1e-6, 1e-6, 1e-6, 1.0])))],
        ),
    ]
    floats = vdb.FloatGrid()
    floats.copyFromArray(data)
    floats.name = "density"
    doubles = vdb.DoubleGrid()
    doubles.copyFromArray(data.astype(np.float64))
    doubles.name = "d"
    vectors = vdb.Vec3SGrid()
    vectors.copyFromArray(np.stack([data] * 3, axis=-1))
    vectors.name = "velocity"
    instance = floats.copy()  # shares the tree: written as an instance
    instance.name = "instance"
    half = floats.deepCopy()
    half.name = "half"
    half.saveFloatAsHalf = True
    empty = vdb.FloatGrid()
    empty.name = "empty"
    for name, grids in (
        ("kinds.vdb", [floats, doubles, vectors]),
        ("instanced.vdb", [floats, instance]),
        ("half.vdb", [half]),
        ("empty.vdb", [empty, floats]),
        ("none.vdb", []),
    ):
        vdb.write(str(tmp_path / name), grids=grids, metadata={"note": "x", "scale": 2.5, "on": True})
        written.append(tmp_path / name)
    for path in written:
        header = vdb_header.check_vdb_file(path)
        if path.name != "none.vdb":
            assert header.grids[-1].end_position == path.stat().st_size, path.name
        if path.name not in ("none.vdb",):
            assert vdb_read.read_vdb(path), path.name
    instance_header = vdb_header.read_vdb_header(tmp_path / "instanced.vdb")
    assert instance_header.grids[1].instance_parent == "density"


def test_a_grid_whose_metadata_is_not_text_is_refused_before_openvdb_reads_it(addon, tmp_path):
    # Found by the fuzz harness: a byte of a grid's metadata name flipped made OpenVDB hand
    # Python a name it could not decode (a UnicodeDecodeError out of the reader), another read
    # past 20 s. A grid's own metadata (after its descriptor) is read here as the file's is.
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    whole = bytearray(_two_grids(vdb, tmp_path / "two.vdb").read_bytes())
    at = whole.find(b"units", vdb_header.read_vdb_header(tmp_path / "two.vdb").grids[0].grid_position)
    whole[at] = 0xFF
    (tmp_path / "bad.vdb").write_bytes(bytes(whole))
    with pytest.raises(VolVizError, match=r"metadata of grid 'density'.*not UTF-8"):
        vdb_header.check_vdb_file(tmp_path / "bad.vdb")
    with pytest.raises(addon.core.errors.VolVizError, match=r"bad\.vdb.*not UTF-8"):
        addon.addon.bridge.vdb_read.read_vdb(tmp_path / "bad.vdb")
