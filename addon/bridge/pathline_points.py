"""Pathlines in Blender: a volume movie's vector steps read frame by frame, particles carried
through them (``core.pathlines``), and an animated point cloud of them: a mesh of the
particles whose shape key a frame holds their positions then (keyed on at its frame only),
with a Geometry Nodes Mesh to Points modifier so that Cycles and EEVEE render each as a
sphere of ``radius``, coloured by its first speed (the emission of ``line_color``)."""

from __future__ import annotations

import numpy as np

from ...core.errors import VolVizError
from ...core.transfer_function import preset
from .made_objects import discard, link_made
from .sequence_frames import sequence_stride, volume_file_at
from .streamline_curves import COLOR, emission_material
from .vdb_read import read_vdb_vectors

PATHLINES_KEY = "volviz_pathlines"  # on the object: JSON of what made it
TREE_NAME = "VolViz pathline points"


def movie_frames(obj) -> list[int]:
    """The frames a volume movie shows a step at (its whole range)."""
    data = obj.data
    if not data.is_sequence:
        raise VolVizError(f"{obj.name!r} is not a volume movie (a sequence of steps)", element="pathlines")
    return list(range(data.frame_start, data.frame_start + data.frame_duration))


def frame_times(obj, frames) -> np.ndarray:
    """The physical time at each frame: the steps' times (``volviz_times``; a baked stride's
    in-between frames at the times between), else one time unit a frame."""
    times = np.asarray(obj.get("volviz_times", ()), dtype=np.float64)
    numbers = np.arange(len(frames), dtype=np.float64)
    if len(times) < 2:
        return numbers
    return np.interp(numbers / sequence_stride(obj), np.arange(len(times)), times)


def movie_vectors(obj, frames, grid_name: str | None = None) -> list:
    """The vector grid of every frame's file (in the VDB's placement)."""
    fields = []
    for frame in frames:
        path = volume_file_at(obj, frame)
        if path is None or not path.is_file():
            raise VolVizError(f"the movie has no file at frame {frame}", path=path, element="pathlines")
        found = read_vdb_vectors(path, grid_name)
        if len(found) > 1:
            names = ", ".join(f.field_name for f in found)
            raise VolVizError(f"holds several vector grids ({names}); name one", path=path, element="vector grid")
        fields.append(found[0])
    return fields


def _points_tree(radius: float):
    import bpy

    tree = bpy.data.node_groups.new(TREE_NAME, "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    size = tree.interface.new_socket("Radius", in_out="INPUT", socket_type="NodeSocketFloat")
    size.default_value = radius
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    given, out = tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")
    points = tree.nodes.new("GeometryNodeMeshToPoints")
    material = tree.nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = emission_material()
    tree.links.new(given.outputs["Geometry"], points.inputs["Mesh"])
    tree.links.new(given.outputs["Radius"], points.inputs["Radius"])
    tree.links.new(points.outputs["Points"], material.inputs["Geometry"])
    tree.links.new(material.outputs["Geometry"], out.inputs["Geometry"])
    return tree


def make_pathline_points(collection, name: str, paths, frames, *, radius: float, matrix_world=None, record=None):
    """The animated point cloud of ``paths`` (``core.pathlines.Pathlines``, local positions)
    at ``frames``; all or nothing."""
    import bpy

    count = paths.positions.shape[1]
    mesh = bpy.data.meshes.new(name)
    made = [mesh]
    try:
        mesh.vertices.add(count)
        mesh.vertices.foreach_set("co", paths.positions[0].astype(np.float32).ravel())
        speed = paths.speed[0]
        top = float(speed.max())
        tf = preset("viridis", (float(speed.min()), top if top > speed.min() else top + 1.0), 1.0)
        rgba = np.c_[tf.color_at(tf.normalise(speed)), np.ones(count)]
        mesh.attributes.new(COLOR, "FLOAT_COLOR", "POINT").data.foreach_set("color", rgba.astype(np.float32).ravel())
        obj = bpy.data.objects.new(name, mesh)
        made.append(obj)
        obj.shape_key_add(name="Basis", from_mix=False)
        for k, frame in enumerate(frames):
            key = obj.shape_key_add(name=f"frame {frame}", from_mix=False)
            key.data.foreach_set("co", paths.positions[k].astype(np.float32).ravel())
            for at, value in ((frame - 1, 0.0), (frame, 1.0), (frame + 1, 0.0)):
                key.value = value
                key.keyframe_insert("value", frame=at)
        modifier = obj.modifiers.new("VolViz pathline points", "NODES")
        modifier.node_group = tree = _points_tree(radius)
        made.append(tree)
        return link_made(obj, collection, PATHLINES_KEY, record, matrix_world)
    except BaseException:
        discard(made)
        raise
