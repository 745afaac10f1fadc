"""Streamlines as a user makes them: a SPH snapshot with velocities imported through the
operator (velocity kept as a vector grid), lines added from a seed plane (an Empty), the
scene saved and reopened, F12 in Cycles, EEVEE and the VolViz engine: the lines' pixels lie
inside the volume's projection, and every engine draws them at Cycles' pixels."""

from pathlib import Path

import numpy as np
import pytest
from render_checks import pixels_added_by

from tolerances import (
    SPH_GPU_VS_CPU_REL,
    STREAMLINE_ENGINES_OVERLAP,
    STREAMLINE_PIXEL_DIFFERENCE,
    STREAMLINE_RESAMPLED_RADIUS_BY_H,
)

OMEGA = 2.0  # rad/s about the z axis through the origin


def _rotating_snapshot(path: Path, n: int = 6000, seed: int = 9) -> Path:
    """A SWIFT-layout snapshot of a ball in rigid rotation about z (Velocities = omega z x r)."""
    import h5py

    rng = np.random.default_rng(seed)
    positions = rng.uniform(-1, 1, (4 * n, 3))
    positions = positions[np.linalg.norm(positions, axis=1) < 1][:n] * 0.5
    velocities = OMEGA * np.stack([-positions[:, 1], positions[:, 0], np.zeros(len(positions))], axis=1)
    with h5py.File(path, "w") as f:
        g = f.create_group("PartType0")
        g["Coordinates"] = positions
        g["Masses"] = np.full(len(positions), 1.0 / len(positions))
        g["Velocities"] = velocities
    return path


def _dilated(mask: np.ndarray) -> np.ndarray:
    from scipy.ndimage import binary_dilation

    return binary_dilation(mask, iterations=1)


def _projected_box(scene, obj) -> np.ndarray:
    """The pixels inside the bounding rectangle of the object's box seen by the scene camera."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    corners = [world_to_camera_view(scene, scene.camera, obj.matrix_world @ Vector(c)) for c in obj.bound_box]
    w, h = scene.render.resolution_x, scene.render.resolution_y
    xs = [c.x * w for c in corners]
    ys = [(1 - c.y) * h for c in corners]
    rows, cols = np.mgrid[0:h, 0:w]
    return (cols + 0.5 >= min(xs)) & (cols + 0.5 <= max(xs)) & (rows + 0.5 >= min(ys)) & (rows + 0.5 <= max(ys))


@pytest.fixture
def saved_streamlines(addon, scene, tmp_path):
    """The journey up to the reopened file: (the .blend, the volume's name, the lines' name)."""
    import bpy

    path = _rotating_snapshot(tmp_path / "spin.hdf5")
    result = bpy.ops.volviz.import_particles(
        filepath=str(path), fields="density", vectors="velocity", resolution=40, backend="gpu"
    )
    assert result == {"FINISHED"}
    volume = bpy.context.active_object
    volume.data.grids.load()
    grids = {g.name: g.data_type for g in volume.data.grids}
    assert grids.get("velocity") == "VECTOR_FLOAT" and "velocity_magnitude" in grids
    bpy.ops.object.empty_add(type="PLAIN_AXES", location=(0.0, 0.0, 0.0), rotation=(np.pi / 2, 0.0, 0.0))
    seeds = bpy.context.active_object
    seeds.name, seeds.empty_display_size = "Seeds", 0.3
    bpy.context.view_layer.objects.active = volume
    result = bpy.ops.volviz.add_streamlines(
        seeds="plane", seed_object="Seeds", count=3, tolerance=1e-6, max_length=2.5, radius=0.012
    )
    assert result == {"FINISHED"}
    volume.volviz.max_extinction *= 0.15  # a thinner fog, to see the lines inside it
    names = volume.name, f"{volume.name} streamlines"
    assert names[1] in bpy.data.objects
    blend = tmp_path / "spin.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    return (blend, *names)


def test_the_lines_follow_the_resampled_rotation(addon, saved_streamlines):
    """Seeds on a plane through the axis: each line circles the z axis at its seed's radius,
    within the resampled field's error (bounded by h, as the vector resampling's test)."""
    import bpy

    _blend, volume_name, lines_name = saved_streamlines
    curves = bpy.data.objects[lines_name].data
    assert len(curves.curves) == 9 and {a.name for a in curves.attributes} >= {"speed", "arc", "line_color", "radius"}
    position = np.empty(3 * len(curves.points), np.float32)
    curves.attributes["position"].data.foreach_get("vector", position)
    speed = np.empty(len(curves.points), np.float32)
    curves.attributes["speed"].data.foreach_get("value", speed)
    matrix = np.array(bpy.data.objects[lines_name].matrix_world)
    world = position.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    h = max(bpy.data.objects[volume_name].dimensions) / 40 * 2  # about two voxels: the SPH h here
    for curve in curves.curves:
        part = world[curve.first_point_index : curve.first_point_index + curve.points_length]
        radius = np.hypot(part[:, 0], part[:, 1])
        if radius[0] < 0.05:
            continue  # on the axis: the flow is at rest there
        assert np.ptp(radius) < STREAMLINE_RESAMPLED_RADIUS_BY_H * h
        assert np.ptp(part[:, 2]) < STREAMLINE_RESAMPLED_RADIUS_BY_H * h
        s = speed[curve.first_point_index : curve.first_point_index + curve.points_length]
        assert abs(np.median(s) / (OMEGA * radius[0]) - 1) < SPH_GPU_VS_CPU_REL + STREAMLINE_RESAMPLED_RADIUS_BY_H


def test_cycles_eevee_and_the_volviz_engine_draw_the_lines_at_the_same_pixels(addon, saved_streamlines, tmp_path):
    import bpy

    _blend, volume_name, lines_name = saved_streamlines
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.render.resolution_percentage = 100
    scene.cycles.samples = 8
    lines, volume = bpy.data.objects[lines_name], bpy.data.objects[volume_name]
    box = _projected_box(scene, volume)
    masks = {}
    for engine in ("CYCLES", "VOLVIZ", "BLENDER_EEVEE"):
        masks[engine] = pixels_added_by(lines, scene, engine, tmp_path, STREAMLINE_PIXEL_DIFFERENCE)
        assert masks[engine].sum() > 100, engine
        assert (masks[engine] & box).sum() == masks[engine].sum(), engine
    cycles = masks["CYCLES"]
    # Within a pixel: each engine's line pixels next to Cycles', and Cycles' next to each's.
    for engine in ("VOLVIZ", "BLENDER_EEVEE"):
        other = masks[engine]
        assert (cycles & _dilated(other)).sum() / cycles.sum() > STREAMLINE_ENGINES_OVERLAP, engine
        assert (other & _dilated(cycles)).sum() / other.sum() > STREAMLINE_ENGINES_OVERLAP, engine
