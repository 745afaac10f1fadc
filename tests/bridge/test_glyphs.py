"""Glyphs as a user adds them: arrows on a volume's vector grid (every stride-th vertex) and on
SPH particles with their velocities, through the operator; the Geometry Nodes arrows' tips where
the vectors put them, a colour per magnitude, saved and reopened, rendered in Cycles."""

import numpy as np
from render_checks import pixels_added_by

from tolerances import GLYPH_TIP


def _evaluated_points(obj) -> np.ndarray:
    import bpy

    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    co = np.empty(3 * len(mesh.vertices))
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3)


def _tips(world: np.ndarray, count: int, vectors: np.ndarray) -> np.ndarray:
    arrows = world.reshape(count, -1, 3)
    unit = vectors / np.linalg.norm(vectors, axis=1, keepdims=True)
    return np.array([a[np.argmax(a @ u)] for a, u in zip(arrows, unit, strict=True)])


def test_arrows_on_a_grid_point_along_the_field(addon, scene, tmp_path):
    import bpy

    n = 9
    axis = np.arange(n) * 0.25 - 1.0
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    v = np.stack([-y, x, np.full_like(z, 0.3)], axis=-1).astype(np.float32)
    np.save(tmp_path / "spin.npy", v)
    done = bpy.ops.volviz.import_grid(
        filepath=str(tmp_path / "spin.npy"), use_voxel_size=True, voxel_size=(0.25,) * 3, frame_camera=True
    )
    assert done == {"FINISHED"}
    volume = bpy.context.active_object
    volume.location = (0.5, 0.0, 0.0)
    bpy.context.view_layer.update()
    assert bpy.ops.volviz.add_glyphs(source="grid", stride=2, length=0.4) == {"FINISHED"}
    names = volume.name, f"{volume.name} glyphs"
    assert len(bpy.data.objects[names[1]].data.vertices) == 5**3  # vertices 0, 2, 4, 6, 8 along each axis
    blend = tmp_path / "glyphs.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    glyphs = bpy.data.objects[names[1]]
    ijk = np.stack(np.meshgrid(*[np.arange(0, n, 2)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    placement = bpy.data.objects[names[0]]
    matrix = np.array(placement.matrix_world)
    vdb = addon.addon.bridge.vdb_read.read_vdb_vectors(bpy.path.abspath(placement.data.filepath))[0]
    local = ijk @ vdb.index_to_world[:3, :3].T + vdb.index_to_world[:3, 3]
    points = local @ matrix[:3, :3].T + matrix[:3, 3]
    vectors = v[ijk[:, 0], ijk[:, 1], ijk[:, 2]].astype(np.float64)
    magnitude = np.linalg.norm(vectors, axis=1)
    expected = points + vectors / magnitude[:, None] * (0.4 * magnitude / magnitude.max())[:, None]
    world = _evaluated_points(glyphs) @ np.array(glyphs.matrix_world)[:3, :3].T + np.array(glyphs.matrix_world)[:3, 3]
    np.testing.assert_allclose(_tips(world, len(points), vectors), expected, atol=GLYPH_TIP)
    colour = np.empty(4 * len(points), np.float32)
    glyphs.data.attributes["line_color"].data.foreach_get("color", colour)
    colour = colour.reshape(-1, 4)
    assert not np.allclose(colour[np.argmin(magnitude)], colour[np.argmax(magnitude)])  # by magnitude
    # F12 in Cycles shows them (the pixels where the render with them differs from without).
    scene = bpy.context.scene
    scene.cycles.samples = 4
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100
    assert pixels_added_by(glyphs, scene, "CYCLES", tmp_path, 0.05).sum() > 50


def test_arrows_on_particles_carry_their_velocities(addon, scene, tmp_path):
    import bpy

    rng = np.random.default_rng(2)
    p = rng.normal(size=(500, 3)) * 0.3
    v = np.stack([-p[:, 1], p[:, 0], np.zeros(len(p))], axis=1)
    table = np.column_stack([p, np.full(len(p), 1.0 / len(p)), v])
    np.savetxt(tmp_path / "spin.csv", table, delimiter=",", header="x,y,z,mass,vx,vy,vz", comments="")
    done = bpy.ops.volviz.import_particles(filepath=str(tmp_path / "spin.csv"), resolution=16, point_cloud=True)
    assert done == {"FINISHED"}
    points = bpy.data.objects["spin particles"]
    done = bpy.ops.volviz.add_glyphs(source="points", points_object=points.name, attribute="velocity", stride=5)
    assert done == {"FINISHED"}
    glyphs = bpy.data.objects[f"{points.name} glyphs"]
    assert len(glyphs.data.vertices) == 100
    magnitude = np.linalg.norm(v[::5], axis=1)
    length = np.empty(100, np.float32)
    glyphs.data.attributes["magnitude"].data.foreach_get("value", length)
    np.testing.assert_allclose(length, magnitude, rtol=1e-6)
    world = _evaluated_points(glyphs)
    tips = _tips(world, 100, v[::5])
    assert np.all(np.linalg.norm(tips - p[::5], axis=1) <= np.linalg.norm(tips - p[::5], axis=1).max() + 1e-9)
    spans = np.linalg.norm(tips - p[::5], axis=1)
    np.testing.assert_allclose(spans / spans.max(), magnitude / magnitude.max(), atol=GLYPH_TIP * 10)


def test_a_missing_attribute_is_named(addon, scene, tmp_path):
    import bpy
    import pytest

    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    with pytest.raises(RuntimeError, match="has no point vector attribute 'velocity'"):
        bpy.ops.volviz.add_glyphs(source="points", points_object=cube.name)
    assert not any(o.name.endswith("glyphs") for o in bpy.data.objects)
