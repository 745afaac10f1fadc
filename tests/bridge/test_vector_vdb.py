"""Vector fields in OpenVDB files: written as Vec3s grids beside scalar grids, read back the
same (values, placement, units), Blender reads each as one vector grid, and the scalar
readers keep reading the float grids of the same file."""

import numpy as np
import pytest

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


def test_an_imported_vector_file_keeps_its_vectors_as_a_vec3s_grid(addon, scene, tmp_path):
    """A NumPy (nx, ny, nz, 3) array imported through the operator: the object shows the
    magnitude, the VDB holds the vector grid equal to the array at the import's placement,
    and the Data panel's streamlines find it."""
    import bpy

    v = np.random.default_rng(3).normal(size=(6, 5, 4, 3)).astype(np.float32)
    np.save(tmp_path / "flow.npy", v)
    done = bpy.ops.volviz.import_grid(filepath=str(tmp_path / "flow.npy"), use_voxel_size=True, voxel_size=(0.5,) * 3)
    assert done == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.volviz.field_name == "flow_magnitude"
    obj.data.grids.load()
    assert {g.name: g.data_type for g in obj.data.grids}["flow"] == "VECTOR_FLOAT"
    (field,) = addon.addon.bridge.vdb_read.read_vdb_vectors(bpy.path.abspath(obj.data.filepath))
    np.testing.assert_array_equal(field.data, v)
    scalar = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(obj.data.filepath), "flow_magnitude")[0]
    np.testing.assert_allclose(field.index_to_world, scalar.index_to_world)
    assert field.voxel_size == (0.5, 0.5, 0.5)


def test_an_fe_mesh_vector_imported_on_the_gpu_is_the_linear_field(addon, scene, tmp_path):
    """A .vtu's linear point vector through the FE import operator (the GPU pass): the VDB's
    vector grid is the field at the voxels (the GPU's float32 interpolation), streamlines run on it."""
    import bpy
    import meshio

    from fe_meshes import HEX_TO_TETS, jittered_hexes
    from tolerances import FE_GPU_VS_CPU_REL

    points, hexes = jittered_hexes(n=4, jitter=0.2, seed=2)
    tets = np.concatenate([hexes[:, list(p)] for p in HEX_TO_TETS])
    v = np.stack([points[:, 1] - 0.5, 0.5 - points[:, 0], 0.1 + 0.0 * points[:, 2]], axis=1)
    meshio.write(tmp_path / "swirl.vtu", meshio.Mesh(points, [("tetra", tets)], point_data={"v": v}))
    done = bpy.ops.volviz.import_fe_mesh(filepath=str(tmp_path / "swirl.vtu"), vectors="v", resolution=12)
    assert done == {"FINISHED"}
    obj = bpy.context.active_object
    assert obj.volviz.field_name == "v_magnitude"
    (field,) = addon.addon.bridge.vdb_read.read_vdb_vectors(bpy.path.abspath(obj.data.filepath))
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in field.shape], indexing="ij"), axis=-1)
    x = ijk @ field.index_to_world[:3, :3].T + field.index_to_world[:3, 3]
    expected = np.stack([x[..., 1] - 0.5, 0.5 - x[..., 0], np.full(x.shape[:3], 0.1)], axis=-1)
    inside = np.all((x > 1e-6) & (x < 1 - 1e-6), axis=-1)  # the VDB's ring of face copies lies outside
    assert np.abs(field.data[inside] - expected[inside]).max() < FE_GPU_VS_CPU_REL * 10
    bpy.ops.object.empty_add(location=(0.75, 0.5, 0.2))
    seeds = bpy.context.active_object
    seeds.name = "S"
    bpy.context.view_layer.objects.active = obj
    # Its display size 1: both seeds (the line's ends) outside the mesh: a clear refusal, nothing made.
    with pytest.raises(RuntimeError, match="no streamline has two points"):
        bpy.ops.volviz.add_streamlines(seeds="line", seed_object="S", count=2, max_length=1.0)
    assert not any(o.type == "CURVES" for o in bpy.data.objects)
    seeds.empty_display_size = 0.1
    done = bpy.ops.volviz.add_streamlines(seeds="line", seed_object="S", count=2, max_length=1.0)
    assert done == {"FINISHED"}
