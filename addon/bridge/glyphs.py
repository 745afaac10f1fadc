"""Glyphs: an arrow at sample points of a vector grid (every ``stride``-th vertex along each
axis, at most ``max_count``), along the vector, as long as its magnitude times ``scale`` and
coloured by it through the colour map; or at the points of a mesh or point cloud that carry a
vector attribute (SPH particles with their velocities).

The object is a mesh of the points (attributes ``vector``, ``magnitude`` and ``line_color``)
with a Geometry Nodes modifier that instances an arrow on each (Instance on Points, the
rotation aligned to ``vector``, the scale ``magnitude * Scale``; its inputs Scale, Shaft and
Head stay editable) and realises them, so Cycles and EEVEE render them and the exporters see
the arrows; the material emits ``line_color`` as the streamlines' does."""

from __future__ import annotations

import numpy as np

from ...core.errors import VolVizError
from ...core.transfer_function import preset
from .made_objects import discard, link_made
from .streamline_curves import COLOR, emission_material

GLYPHS_KEY = "volviz_glyphs"  # on the object: JSON of what made it
VECTOR = "vector"
MAGNITUDE = "magnitude"
TREE_NAME = "VolViz glyphs"
SHAFT, HEAD = 0.03, 0.08  # the arrow's shaft and head radii, of its length (the head 3 HEAD long)


def grid_samples(field, stride: int, max_count: int, floor: float = 0.0):
    """(points (N, 3), vectors (N, 3)) at every ``stride``-th vertex of a ``VectorVolume``
    (in its placement), the stride grown until at most ``max_count`` remain; vertices whose
    magnitude is not above ``floor`` are left out (no arrow for a fluid at rest)."""
    if stride < 1 or max_count < 1:
        raise VolVizError(f"stride and count must be >= 1, got {stride} and {max_count}", element="glyphs")
    while True:
        picked = field.data[::stride, ::stride, ::stride]
        if picked[..., 0].size <= max_count:
            break
        stride += 1
    ijk = np.stack(np.meshgrid(*[np.arange(0, n, stride) for n in field.shape], indexing="ij"), axis=-1)
    points = ijk.reshape(-1, 3).astype(np.float64) @ field.index_to_world[:3, :3].T + field.index_to_world[:3, 3]
    vectors = picked.reshape(-1, 3).astype(np.float64)
    keep = np.linalg.norm(vectors, axis=1) > floor
    if not keep.any():
        raise VolVizError(f"every sampled vector of {field.field_name!r} is zero", element="glyphs")
    return points[keep], vectors[keep], stride


def _arrow_tree(shaft: float, head: float):
    """The node group: the mesh's points -> an arrow each, realised, with the material."""
    import bpy

    tree = bpy.data.node_groups.new(TREE_NAME, "GeometryNodeTree")
    face = tree.interface
    face.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    scale_socket = face.new_socket("Scale", in_out="INPUT", socket_type="NodeSocketFloat")
    shaft_socket = face.new_socket("Shaft", in_out="INPUT", socket_type="NodeSocketFloat")
    head_socket = face.new_socket("Head", in_out="INPUT", socket_type="NodeSocketFloat")
    face.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    scale_socket.default_value, shaft_socket.default_value, head_socket.default_value = 1.0, shaft, head
    nodes, links = tree.nodes, tree.links
    given, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    # The arrow along +z from 0 to 1: a shaft to 1 - 3 head, a cone of radius head beyond.
    cylinder = nodes.new("GeometryNodeMeshCylinder")
    cylinder.inputs["Vertices"].default_value = 8
    cone = nodes.new("GeometryNodeMeshCone")
    cone.inputs["Vertices"].default_value = 8
    head_depth = nodes.new("ShaderNodeMath")
    head_depth.operation = "MULTIPLY"
    head_depth.inputs[1].default_value = 3.0
    links.new(given.outputs["Head"], head_depth.inputs[0])
    shaft_depth = nodes.new("ShaderNodeMath")
    shaft_depth.operation = "SUBTRACT"
    shaft_depth.inputs[0].default_value = 1.0
    links.new(head_depth.outputs[0], shaft_depth.inputs[1])
    links.new(given.outputs["Shaft"], cylinder.inputs["Radius"])
    links.new(shaft_depth.outputs[0], cylinder.inputs["Depth"])
    links.new(given.outputs["Head"], cone.inputs["Radius Bottom"])
    links.new(head_depth.outputs[0], cone.inputs["Depth"])
    # Blender's cylinder is centred on the origin, its cone stands on it: the shaft up by half
    # its depth, the cone by the shaft's depth.
    shaft_move, cone_move = nodes.new("GeometryNodeTransform"), nodes.new("GeometryNodeTransform")
    half_shaft = nodes.new("ShaderNodeMath")
    half_shaft.operation = "MULTIPLY"
    half_shaft.inputs[1].default_value = 0.5
    links.new(shaft_depth.outputs[0], half_shaft.inputs[0])
    shaft_offset = nodes.new("ShaderNodeCombineXYZ")
    links.new(half_shaft.outputs[0], shaft_offset.inputs["Z"])
    links.new(cylinder.outputs["Mesh"], shaft_move.inputs["Geometry"])
    links.new(shaft_offset.outputs[0], shaft_move.inputs["Translation"])
    cone_offset = nodes.new("ShaderNodeCombineXYZ")
    links.new(shaft_depth.outputs[0], cone_offset.inputs["Z"])
    links.new(cone.outputs["Mesh"], cone_move.inputs["Geometry"])
    links.new(cone_offset.outputs[0], cone_move.inputs["Translation"])
    arrow = nodes.new("GeometryNodeJoinGeometry")
    links.new(shaft_move.outputs["Geometry"], arrow.inputs["Geometry"])
    links.new(cone_move.outputs["Geometry"], arrow.inputs["Geometry"])
    # One on each point: turned onto the vector, scaled by the magnitude.
    points = nodes.new("GeometryNodeMeshToPoints")
    links.new(given.outputs["Geometry"], points.inputs["Mesh"])
    vector = nodes.new("GeometryNodeInputNamedAttribute")
    vector.data_type = "FLOAT_VECTOR"
    vector.inputs["Name"].default_value = VECTOR
    magnitude = nodes.new("GeometryNodeInputNamedAttribute")
    magnitude.data_type = "FLOAT"
    magnitude.inputs["Name"].default_value = MAGNITUDE
    align = nodes.new("FunctionNodeAlignRotationToVector")
    align.axis = "Z"
    links.new(vector.outputs["Attribute"], align.inputs["Vector"])
    length = nodes.new("ShaderNodeMath")
    length.operation = "MULTIPLY"
    links.new(magnitude.outputs["Attribute"], length.inputs[0])
    links.new(given.outputs["Scale"], length.inputs[1])
    instance = nodes.new("GeometryNodeInstanceOnPoints")
    links.new(points.outputs["Points"], instance.inputs["Points"])
    links.new(arrow.outputs["Geometry"], instance.inputs["Instance"])
    links.new(align.outputs["Rotation"], instance.inputs["Rotation"])
    links.new(length.outputs[0], instance.inputs["Scale"])
    realize = nodes.new("GeometryNodeRealizeInstances")
    links.new(instance.outputs["Instances"], realize.inputs["Geometry"])
    material = nodes.new("GeometryNodeSetMaterial")
    material.inputs["Material"].default_value = emission_material()
    links.new(realize.outputs["Geometry"], material.inputs["Geometry"])
    links.new(material.outputs["Geometry"], out.inputs["Geometry"])
    return tree


def make_glyphs_object(collection, name: str, points, vectors, *, length: float, tf=None, matrix_world=None,
                       record=None):  # fmt: skip
    """A mesh of the points with the arrows' modifier (see the module), the longest arrow
    ``length`` long (world, before ``matrix_world``); all or nothing."""
    import bpy

    points, vectors = np.asarray(points, np.float64), np.asarray(vectors, np.float64)
    magnitude = np.linalg.norm(vectors, axis=1)
    top = float(magnitude.max())
    if not top > 0:
        raise VolVizError("every vector is zero: no arrow to draw", element="glyphs")
    tf = tf or preset("viridis", (float(magnitude.min()), top if top > magnitude.min() else top + 1.0), 1.0)
    rgb = tf.color_at(tf.normalise(magnitude))
    mesh = bpy.data.meshes.new(name)
    made = [mesh]
    try:
        mesh.vertices.add(len(points))
        mesh.vertices.foreach_set("co", points.astype(np.float32).ravel())
        for key, kind, values, prop in (
            (VECTOR, "FLOAT_VECTOR", vectors, "vector"),
            (MAGNITUDE, "FLOAT", magnitude, "value"),
            (COLOR, "FLOAT_COLOR", np.c_[rgb, np.ones(len(rgb))], "color"),
        ):
            mesh.attributes.new(key, kind, "POINT").data.foreach_set(prop, np.asarray(values, np.float32).ravel())
        obj = bpy.data.objects.new(name, mesh)
        made.append(obj)
        modifier = obj.modifiers.new("VolViz glyphs", "NODES")
        modifier.node_group = tree = _arrow_tree(SHAFT, HEAD)
        made.append(tree)
        for item in tree.interface.items_tree:
            if getattr(item, "name", "") == "Scale" and item.in_out == "INPUT":  # Blender 5's modifier inputs
                getattr(modifier.properties.inputs, item.identifier).value = float(length / top)
        return link_made(obj, collection, GLYPHS_KEY, record, matrix_world)
    except BaseException:
        discard(made)
        raise
