"""Vector fields in OpenVDB files: written as Vec3s grids beside scalar grids, read back the
same (values, placement, units), Blender reads each as one vector grid, and the scalar
readers keep reading the float grids of the same file."""

import numpy as np

from volviz.core.vector_fields import VectorVolume
from volviz.core.volume import Volume


def _rotation(shape, affine, omega=(0.0, 0.0, 1.5)):
    ijk = np.stack(np.meshgrid(*(np.arange(n, dtype=np.float64) for n in shape), indexing="ij"), axis=-1)
    points = ijk @ affine[:3, :3].T + affine[:3, 3]
    return np.cross(np.asarray(omega), points)


def test_a_vector_field_round_trips_through_a_vec3s_grid(addon, tmp_path):
    import bpy

    affine = np.diag([0.1, 0.08, 0.05, 1.0])
    affine[:3, 3] = (-0.4, -0.2, 0.1)
    field = VectorVolume(_rotation((8, 7, 6), affine), affine, "velocity", "m/s")
    speed = field.magnitude()
    path = addon.addon.bridge.vdb_write.write_vector_vdb(tmp_path / "flow.vdb", [field], [speed])
    back = addon.addon.bridge.vdb_read.read_vdb_vectors(path)
    assert len(back) == 1 and back[0].field_name == "velocity" and back[0].units == "m/s"
    np.testing.assert_array_equal(back[0].data, field.data)
    np.testing.assert_allclose(back[0].index_to_world, affine, rtol=1e-12, atol=1e-15)
    scalars = addon.addon.bridge.vdb_read.read_vdb(path)
    assert [v.field_name for v in scalars] == ["velocity_magnitude"]
    np.testing.assert_array_equal(scalars[0].data, speed.data)
    volume = bpy.data.volumes.new("flow")
    try:
        volume.filepath = str(path)
        volume.grids.load()
        kinds = {g.name: (g.data_type, g.channels) for g in volume.grids}
    finally:
        bpy.data.volumes.remove(volume)
    assert kinds["velocity"] == ("VECTOR_FLOAT", 3)
    assert kinds["velocity_magnitude"][0] == "FLOAT"


def test_a_file_without_vector_grids_says_so(addon, tmp_path):
    import pytest

    path = addon.addon.bridge.vdb_write.write_vdb(tmp_path / "s.vdb", [Volume(np.ones((3, 3, 3)), np.eye(4))])
    with pytest.raises(addon.core.errors.VolVizError, match=r"s\.vdb: holds no vector grid \(vec3s, vec3d\)"):
        addon.addon.bridge.vdb_read.read_vdb_vectors(path)
