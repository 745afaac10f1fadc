"""PLY files are checked before meshio reads them: meshio loops for ever at the end of a
binary PLY cut inside its header, and reads a binary PLY whose ``element vertex`` claims more
rows than it holds on into the next element's bytes (a particle made of face indices). Each
file here is a valid one written by meshio, then cut or edited by hand; the reads that hang run
in the fuzz harness's child process, so a hang shows as one."""

from pathlib import Path

import fuzz_inputs
import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.particle_readers import read_particles

POINTS = 10


def _ply(path: Path, *, binary: bool = True, faces: bool = True) -> bytes:
    import meshio

    xyz = np.random.default_rng(0).random((POINTS, 3))
    cells = [("triangle", np.array([[0, 1, 2], [2, 3, 4]]))] if faces else [("vertex", np.arange(POINTS)[:, None])]
    meshio.Mesh(xyz, cells, point_data={"h": np.full(POINTS, 0.1)}).write(path, binary=binary)
    return path.read_bytes()


def _read_in_child(path: Path) -> dict:
    worker = fuzz_inputs.Worker()
    try:
        return worker.run(fuzz_inputs.Case("ply", "particles", "by hand", str(path)), timeout=10.0)
    finally:
        worker.stop()


def test_the_valid_files_read(tmp_path):
    for binary in (True, False):
        for faces in (True, False):
            _ply(tmp_path / "p.ply", binary=binary, faces=faces)
            assert len(read_particles(tmp_path / "p.ply").masses) == POINTS


@pytest.mark.parametrize("cut", [4, 64])
def test_a_binary_ply_cut_inside_its_header_is_refused_naming_the_cut(tmp_path, cut):
    data = _ply(tmp_path / "whole.ply")
    (tmp_path / "cut.ply").write_bytes(data[:cut])
    result = _read_in_child(tmp_path / "cut.ply")
    assert result["outcome"] == "refused", result
    assert "cut.ply" in result["detail"] and "end_header" in result["detail"], result


def test_a_header_line_that_is_not_ply_is_refused_naming_it(tmp_path):
    data = _ply(tmp_path / "whole.ply")
    for old, new, named in (
        (b"format binary_little_endian 1.0", b"format binary_middle_endian 1.0", "format"),
        (b"property double x", b"property quadruple x", "property"),
        (b"element vertex 10", b"element vertex -3", "element vertex"),
        (b"element vertex 10", b"element vertex 1e3", "element vertex"),
    ):
        (tmp_path / "bad.ply").write_bytes(data.replace(old, new, 1))
        with pytest.raises(VolVizError, match=named) as err:
            read_particles(tmp_path / "bad.ply")
        assert "bad.ply" in str(err.value)


@pytest.mark.parametrize("faces", [True, False], ids=["faces", "points only"])
@pytest.mark.parametrize("binary", [True, False], ids=["binary", "ascii"])
@pytest.mark.parametrize("claimed", [POINTS + 1, 1000])
def test_more_vertices_than_the_file_holds_are_refused(tmp_path, binary, faces, claimed):
    # Binary, points only, one more: meshio read the vertex element's bytes on into the
    # next element's as an eleventh particle (1.4e-309...); the others failed inside meshio
    # with a reason that did not say which element lies.
    data = _ply(tmp_path / "whole.ply", binary=binary, faces=faces)
    (tmp_path / "more.ply").write_bytes(data.replace(b"element vertex 10", b"element vertex %d" % claimed, 1))
    result = _read_in_child(tmp_path / "more.ply")
    assert result["outcome"] == "refused", result
    assert "more.ply" in result["detail"] and "vertex" in result["detail"], result
