"""Derived fields in Blender: a rotation's vorticity and a source's divergence from a vector
file imported through the operator, each a new volume whose VDB holds 2 omega and 3 s."""

import numpy as np

from tolerances import VECTOR_LINEAR_EXACT


def test_vorticity_and_divergence_as_new_volumes(addon, scene, tmp_path):
    import bpy

    axis = np.arange(9) * 0.25
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    omega, s = 1.5, 0.7
    v = np.stack([-omega * y + s * x, omega * x + s * y, s * z], axis=-1).astype(np.float32)
    np.save(tmp_path / "flow.npy", v)
    done = bpy.ops.volviz.import_grid(filepath=str(tmp_path / "flow.npy"), use_voxel_size=True, voxel_size=(0.25,) * 3)
    assert done == {"FINISHED"}
    flow = bpy.context.active_object
    for derived, expected in (("curl_magnitude", 2 * omega), ("divergence", 3 * s)):
        bpy.context.view_layer.objects.active = flow
        assert bpy.ops.volviz.add_derived_field(derived=derived) == {"FINISHED"}
        made = bpy.context.active_object
        assert made != flow and made.type == "VOLUME"
        np.testing.assert_array_equal(np.array(made.matrix_world), np.array(flow.matrix_world))
        volume = addon.addon.bridge.vdb_read.read_vdb(bpy.path.abspath(made.data.filepath))[0]
        assert volume.field_name == f"flow_{derived}" and made.volviz.field_name == volume.field_name
        assert np.abs(volume.data - expected).max() < VECTOR_LINEAR_EXACT * expected
