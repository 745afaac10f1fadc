"""Pathlines of a volume movie as a user makes them: a numbered series of NumPy vector steps
imported as a Volume Series (its vectors baked as Vec3s grids), particles seeded on an Empty
and carried through it; at each frame the evaluated point cloud is where the closed form puts
the particles (a uniform field linear in time: x0 + a t + b t^2 / 2, t in frames), saved and
reopened, rendered in Cycles."""

import numpy as np
from render_checks import pixels_added_by

from tolerances import PATHLINE_QUADRATIC

A, B = np.array([0.2, 0.1, 0.0]), np.array([0.1, -0.05, 0.04])


def test_pathlines_follow_the_movie(addon, scene, tmp_path):
    import bpy

    folder = tmp_path / "flow"
    folder.mkdir()
    for step in range(5):
        v = np.broadcast_to((A + B * step).astype(np.float32), (9, 9, 9, 3)).copy()
        np.save(folder / f"flow_{step + 1:04d}.npy", v)
    done = bpy.ops.volviz.import_series(filepath=str(folder / "flow_0001.npy"), out_folder=str(tmp_path / "baked"))
    assert done == {"FINISHED"}
    movie = bpy.context.active_object
    assert movie.data.is_sequence and movie.data.frame_duration == 5
    bpy.ops.object.empty_add(location=(2.0, 3.0, 2.0))
    bpy.context.active_object.name, bpy.context.active_object.empty_display_size = "Seeds", 1.0
    bpy.context.view_layer.objects.active = movie
    done = bpy.ops.volviz.add_pathlines(seeds="plane", seed_object="Seeds", count=3, substeps=2, radius=0.6)
    assert done == {"FINISHED"}
    names = movie.name, f"{movie.name} pathlines"
    blend = tmp_path / "movie.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    points = bpy.data.objects[names[1]]
    seeds = None
    for k, frame in enumerate(range(bpy.data.objects[names[0]].data.frame_start, 6)):
        scene.frame_set(frame)
        geometry = points.evaluated_get(bpy.context.evaluated_depsgraph_get()).evaluated_geometry()
        cloud = geometry.pointcloud
        assert len(cloud.points) == 9  # what renders: the modifier's point cloud
        co = np.empty(3 * len(cloud.points))
        cloud.attributes["position"].data.foreach_get("vector", co)
        world = co.reshape(-1, 3) @ np.array(points.matrix_world)[:3, :3].T + np.array(points.matrix_world)[:3, 3]
        seeds = world if seeds is None else seeds
        np.testing.assert_allclose(world, seeds + A * k + B * k**2 / 2, atol=PATHLINE_QUADRATIC * 10)
    scene.frame_set(3)
    scene.cycles.samples = 4
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 96, 72, 100
    assert pixels_added_by(points, scene, "CYCLES", tmp_path, 0.05).sum() > 5
