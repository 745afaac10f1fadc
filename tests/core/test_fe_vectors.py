"""FE vectors kept as vectors (core/mesh_pipeline.py ``vectors``): a point vector field linear
in space, written to a .vtu by meshio, converts exactly at every voxel inside, as the scalar
one does; its magnitude volume carries it."""

import meshio
import numpy as np
import pytest

from fe_meshes import HEX_TO_TETS, jittered_hexes, voxel_centres
from tolerances import FE_LINEAR_ABS
from volviz.core.errors import VolVizError
from volviz.core.mesh_pipeline import mesh_steps
from volviz.core.progress import run_steps
from volviz.core.vector_fields import carried_vector


def _linear_vectors(x):
    return np.stack([2.0 * x[..., 0] - x[..., 1], 0.5 * x[..., 2] + 1.0, -x[..., 0] + 3.0 * x[..., 1]], axis=-1)


def _tetra_file(tmp_path):
    points, hexes = jittered_hexes(n=5, jitter=0.3, seed=1)
    tets = np.concatenate([hexes[:, list(p)] for p in HEX_TO_TETS])
    path = tmp_path / "flow.vtu"
    meshio.write(path, meshio.Mesh(points, [("tetra", tets)], point_data={"v": _linear_vectors(points),
                                                                         "T": points[:, 0]}))  # fmt: skip
    return path


def test_a_linear_point_vector_field_is_exact_inside(tmp_path):
    result = run_steps(mesh_steps(_tetra_file(tmp_path), vectors=("v",), resolution=16))
    (volume,) = result.volumes
    assert volume.field_name == "v_magnitude" and volume.vector_name == "v"
    field = carried_vector(volume)
    centres = voxel_centres(result.grid)
    inside = volume.active
    assert inside.all()  # the mesh fills its box
    assert np.abs(field.data - _linear_vectors(centres)).max() < FE_LINEAR_ABS * 4  # components up to ~4
    np.testing.assert_allclose(volume.data, np.linalg.norm(field.data.astype(np.float64), axis=-1), rtol=1e-6)


def test_scalars_and_vectors_together_and_a_missing_vector(tmp_path):
    path = _tetra_file(tmp_path)
    result = run_steps(mesh_steps(path, fields=("T",), vectors=("v",), resolution=8))
    assert [v.field_name for v in result.volumes] == ["T", "v_magnitude"]
    with pytest.raises(VolVizError, match=r"no vector field 'T' \(vectors: v\)"):
        run_steps(mesh_steps(path, vectors=("T",), resolution=8))
