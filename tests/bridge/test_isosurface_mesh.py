"""The preview's isosurface as a mesh that Cycles renders (Isosurface to Mesh).

A Gaussian blob exp(-r^2 / s): its isosurface at threshold c is the sphere of radius
sqrt(-s ln c). The mesh Blender's Volume to Mesh makes must lie on that sphere (mean
vertex radius within ``ISO_MESH_RADIUS_VOXELS``) and follow the Threshold when it is
edited; rendered in Cycles, its silhouette must cover the preview's (F12 with the VolViz
engine in iso mode) with intersection over union at least ``ISO_MESH_IOU``.
"""

import math

import numpy as np
import pytest

from tolerances import FLOAT32_ROUNDING_ABS, ISO_MESH_IOU, ISO_MESH_RADIUS_VOXELS

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

N, VOXEL, S = 32, 0.05, 0.25 / math.log(2.0)  # threshold 0.5 at r = 0.5
CENTRE = np.full(3, (N - 1) / 2 * VOXEL)


def _blob(addon, scene, tmp_path):
    import bpy

    i = (np.arange(N) - (N - 1) / 2) * VOXEL
    x, y, z = np.meshgrid(i, i, i, indexing="ij")
    np.save(tmp_path / "blob.npy", np.exp(-(x * x + y * y + z * z) / S).astype(np.float32))
    assert bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "blob.npy"), use_voxel_size=True, voxel_size=(VOXEL,) * 3, frame_camera=False
    ) == {"FINISHED"}
    obj = bpy.context.active_object
    obj.volviz.preview_mode, obj.volviz.iso_value = "iso", 0.5
    return obj


def _mean_radius(mesh_obj) -> float:
    import bpy

    evaluated = mesh_obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    mesh = evaluated.to_mesh()
    try:
        points = np.array([tuple(v.co) for v in mesh.vertices])
    finally:
        evaluated.to_mesh_clear()
    assert len(points) > 100, "Volume to Mesh made no surface"
    world = points @ np.array(mesh_obj.matrix_world)[:3, :3].T + np.array(mesh_obj.matrix_world)[:3, 3]
    return float(np.linalg.norm(world - CENTRE, axis=1).mean())


def test_the_mesh_lies_on_the_isosurface_and_follows_the_threshold(addon, scene, tmp_path):
    import bpy

    obj = _blob(addon, scene, tmp_path)
    assert bpy.ops.volviz.isosurface_mesh() == {"FINISHED"}
    (mesh_obj,) = addon.addon.bridge.isosurface_mesh.isosurfaces_of(obj)
    assert obj.hide_render and not mesh_obj.hide_render
    for threshold in (0.5, 0.8):
        obj.volviz.iso_value = threshold  # the update callback moves the modifier's threshold
        expected = math.sqrt(-S * math.log(threshold))
        assert _mean_radius(mesh_obj) == pytest.approx(expected, abs=ISO_MESH_RADIUS_VOXELS * VOXEL)
    colour = mesh_obj.data.materials[0].node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value
    tf = addon.addon.bridge.tf_settings.transfer_function_of(obj.volviz)
    np.testing.assert_allclose(colour[:3], tf.classify(np.array([0.8]))[0][0], atol=FLOAT32_ROUNDING_ABS)


def test_cycles_renders_the_preview_isosurface_silhouette(addon, scene, gpu_info, tmp_path):
    import bpy

    from volviz.core.effects import Effects

    _blob(addon, scene, tmp_path)
    camera = addon.core.camera.Camera.perspective(
        addon.core.camera.look_at(CENTRE + (1.2, -2.0, 0.9), CENTRE), 48, 40, math.radians(40), 0.5, 20.0
    )
    addon.addon.bridge.scene_setup.add_camera(scene, camera)
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 48, 40, 100
    scene.render.film_transparent = True
    preview = addon.addon.bridge.render_setup.render_with_engine(scene)[..., 3] > 0.5
    assert bpy.ops.volviz.isosurface_mesh() == {"FINISHED"}
    addon.addon.bridge.cycles_render.configure_cycles(
        scene,
        Effects.for_medium(albedo=0.0, emission=False, environment=False),
        addon.addon.bridge.cycles_render.CyclesSettings(samples=16),
    )
    scene.render.film_transparent = True
    cycles = addon.addon.bridge.cycles_render.render_cycles(scene)[..., 3] > 0.5
    assert preview.sum() > 200, "the view must show the surface"
    iou = (preview & cycles).sum() / (preview | cycles).sum()
    assert iou >= ISO_MESH_IOU, iou


def test_several_isosurfaces_become_meshes_that_follow_them(addon, scene, tmp_path):
    # Nested spheres of the blob, thresholds 0.5 (r = 0.5) and 0.8: a mesh each, on its
    # sphere, with its colour and opacity; a surface edited moves its mesh, one removed takes
    # its mesh with it.
    import bpy

    obj = _blob(addon, scene, tmp_path)
    obj.volviz.iso_opacity = 0.4
    assert bpy.ops.volviz.add_isosurface() == {"FINISHED"}
    inner = obj.volviz.more_isosurfaces[0]
    inner.value, inner.color, inner.opacity = 0.8, (0.2, 0.9, 0.1), 1.0
    assert bpy.ops.volviz.isosurface_mesh() == {"FINISHED"}
    outer_mesh, inner_mesh = addon.addon.bridge.isosurface_mesh.isosurfaces_of(obj)
    for mesh_obj, threshold in ((outer_mesh, 0.5), (inner_mesh, 0.8)):
        expected = math.sqrt(-S * math.log(threshold))
        assert _mean_radius(mesh_obj) == pytest.approx(expected, abs=ISO_MESH_RADIUS_VOXELS * VOXEL)
    bsdf = inner_mesh.data.materials[0].node_tree.nodes["Principled BSDF"]
    np.testing.assert_allclose(bsdf.inputs["Base Color"].default_value[:3], (0.2, 0.9, 0.1), atol=FLOAT32_ROUNDING_ABS)
    assert outer_mesh.data.materials[0].node_tree.nodes["Principled BSDF"].inputs["Alpha"].default_value == (
        pytest.approx(0.4)
    )
    inner.value = 0.7  # the update callback moves its mesh
    assert _mean_radius(inner_mesh) == pytest.approx(math.sqrt(-S * math.log(0.7)), abs=ISO_MESH_RADIUS_VOXELS * VOXEL)
    assert bpy.ops.volviz.remove_isosurface(index=0) == {"FINISHED"}
    assert addon.addon.bridge.isosurface_mesh.isosurfaces_of(obj) == [outer_mesh]
    assert not any(o.name.endswith("Isosurface 2") for o in bpy.data.objects)
