"""FE mesh files whose structure lies: an Exodus ``coordx`` of rank 2 (its columns read
as more coordinates), connectivity stored as floats (n + 0.7 read as n), an element block with
no cells (a mesh of nothing, or a confusing node count), Exodus and meshio files alike. Each
is written by netCDF4 (the reference netCDF library) or meshio, with the lie put in by hand."""

import numpy as np
import pytest

from volviz.core.errors import VolVizError
from volviz.core.fe_files import read_fe_mesh

POINTS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=np.float64)
TETRA = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])


def _exodus(path, *, coordx=None, blocks=(("TETRA", TETRA + 1, "i4"),)):
    """A netCDF-3 Exodus II file: coordinates (``coordx`` replaced when given) and blocks of
    (elem_type, 1-based connectivity, netCDF type)."""
    import netCDF4

    with netCDF4.Dataset(path, "w", format="NETCDF3_CLASSIC") as nc:
        nc.createDimension("num_dim", 3)
        nc.createDimension("num_nodes", len(POINTS))
        nc.createDimension("two", 2)
        for a, axis in enumerate("xyz"):
            if axis == "x" and coordx is not None:
                nc.createVariable("coordx", "f8", ("num_nodes", "two"))[:] = coordx
            else:
                nc.createVariable(f"coord{axis}", "f8", ("num_nodes",))[:] = POINTS[:, a]
        for b, (elem_type, cells, kind) in enumerate(blocks, start=1):
            nc.createDimension(f"num_el_in_blk{b}", len(cells))
            nc.createDimension(f"num_nod_per_el{b}", cells.shape[1])
            connect = nc.createVariable(f"connect{b}", kind, (f"num_el_in_blk{b}", f"num_nod_per_el{b}"))
            connect.elem_type = elem_type
            if len(cells):
                connect[:] = cells
    return path


def _refused(path, match):
    with pytest.raises(VolVizError, match=match) as err:
        read_fe_mesh(path)
    assert path.name in str(err.value) and "np." not in str(err.value), str(err.value)
    return str(err.value)


def test_the_plain_exodus_file_reads(tmp_path):
    mesh = read_fe_mesh(_exodus(tmp_path / "m.exo"))
    assert mesh.points.shape == (5, 3) and mesh.cell_count == 2


def test_an_exodus_coordinate_of_rank_two_is_refused(tmp_path):
    path = _exodus(tmp_path / "rank.exo", coordx=np.stack([POINTS[:, 0]] * 2, axis=1))
    _refused(path, r"coordx.*shape \(5, 2\).*one value per node")


def test_exodus_connectivity_in_floats_that_are_not_whole_is_refused(tmp_path):
    path = _exodus(tmp_path / "float.exo", blocks=(("TETRA", TETRA + 1.7, "f8"),))
    _refused(path, r"element block 1.*node number 1\.7.*not a whole number")
    whole = read_fe_mesh(_exodus(tmp_path / "whole.exo", blocks=(("TETRA", TETRA + 1.0, "f8"),)))
    np.testing.assert_array_equal(whole.cells["tetra"], TETRA)  # whole numbers stored as floats read


def test_meshio_connectivity_in_floats_that_are_not_whole_is_refused():
    import meshio

    from volviz.core.fe_mesh import mesh_from_meshio

    mesh = meshio.Mesh(POINTS, [("tetra", TETRA.astype(float))])
    mesh.cells[0].data = TETRA + 0.7  # as a reader hands floats over
    with pytest.raises(VolVizError, match=r"tetra block 0.*node index 0\.7.*not a whole number"):
        mesh_from_meshio(mesh, "m.vtu")


def test_a_mesh_of_empty_blocks_is_refused_and_an_empty_block_beside_others_is_noted(tmp_path):
    empty = np.zeros((0, 8), dtype=np.int64)
    _refused(_exodus(tmp_path / "empty.exo", blocks=(("HEX8", empty, "i4"),)), r"no cells.*empty")
    notes = []
    mesh = read_fe_mesh(
        _exodus(tmp_path / "some.exo", blocks=(("TETRA", TETRA + 1, "i4"), ("HEX8", empty[:, :4], "i4"))),
        notes=notes,
    )
    assert mesh.cell_count == 2
    assert any("block 2" in note and "no cells" in note for note in notes), notes
