"""Streamlines in Blender: seeds from the scene (an Empty's plane or line, a mesh's or point
cloud's points, the voxels where a scalar grid passes a value), the lines traced through a
volume's vector grid (``core.streamlines``, the CPU reference) and made a Curves object
(Blender's hair curves: Cycles and EEVEE render them as tubes) with per-point attributes:
``speed`` (|v|), ``arc`` (length travelled), ``color`` (the transfer function's colour of the
speed) and ``radius`` (fixed, or growing with the speed). Its material emits ``color``.

Lines are traced in the VDB's own coordinates (the grid's placement) and the object is given
the volume object's matrix, so they sit where the volume is drawn and rendered."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...core.errors import VolVizError
from ...core.transfer_function import TransferFunction, preset
from .made_objects import discard, link_made
from .vdb_read import read_vdb, read_vdb_vectors

SPEED = "speed"
ARC = "arc"
COLOR = "line_color"
SEED_SHAPES = ("plane", "line", "points", "threshold")
OWN_ATTRIBUTES = ("position", "radius", SPEED, ARC, COLOR)
MATERIAL_NAME = "VolViz streamlines"
STREAMLINES_KEY = "volviz_streamlines"  # on the Curves object: JSON of what made it


@dataclass(frozen=True)
class LineLook:
    """radius : tube radius in world units (at the largest speed when ``by_speed``)
    by_speed : the radius grows with the speed, from ``radius * thinnest`` at speed 0
    tf : the colour map of the speed (None: ``colors`` over the lines' speeds)
    colors : a transfer function's colour points, ((u, (r, g, b)), ...), stretched over the
        lines' speeds (None: viridis); the operator gives the volume's own"""

    radius: float = 0.01
    by_speed: bool = False
    thinnest: float = 0.2
    tf: TransferFunction | None = None
    colors: tuple | None = None

    def __post_init__(self):
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise VolVizError(f"radius must be > 0, got {self.radius}", element="streamlines")
        if not 0 <= self.thinnest <= 1:
            raise VolVizError(f"thinnest must be in [0, 1], got {self.thinnest}", element="streamlines")


def seeds_on_empty(empty, shape: str, count: int) -> np.ndarray:
    """(N, 3) world seeds on an Empty: ``plane``, count x count over its local XY square
    [-size, size]^2; ``line``, count along its local X axis from -size to size (size: its
    display size; its scale and rotation apply)."""
    if shape not in ("plane", "line"):
        raise VolVizError(f"an Empty seeds a plane or a line, not {shape!r}", element="seeds")
    if count < 1:
        raise VolVizError(f"seed count must be >= 1, got {count}", element="seeds")
    size = float(getattr(empty, "empty_display_size", 1.0))
    t = np.linspace(-size, size, count) if count > 1 else np.zeros(1)
    if shape == "line":
        local = np.stack([t, np.zeros_like(t), np.zeros_like(t)], axis=1)
    else:
        u, v = np.meshgrid(t, t, indexing="ij")
        local = np.stack([u.ravel(), v.ravel(), np.zeros(u.size)], axis=1)
    matrix = np.array(empty.matrix_world, dtype=np.float64)
    return local @ matrix[:3, :3].T + matrix[:3, 3]


def seeds_of_points(obj) -> np.ndarray:
    """(N, 3) world positions of a mesh's vertices or a point cloud's points."""
    data = obj.data
    items = getattr(data, "vertices", None) if obj.type == "MESH" else getattr(data, "points", None)
    if items is None or len(items) == 0:
        raise VolVizError(f"object {obj.name!r} has no points to seed from", element="seeds")
    flat = np.empty(3 * len(items))
    key = "co"
    items.foreach_get(key, flat)
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    return flat.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]


def seeds_above(volume, value: float, count: int) -> np.ndarray:
    """(N <= count, 3) world seeds (in the volume's placement) at voxels where ``volume``
    exceeds ``value``, every k-th of them in index order so that they spread over the region."""
    where = np.argwhere(volume.data > value)
    if len(where) == 0:
        raise VolVizError(
            f"no voxel of {volume.field_name!r} is above {value:g} (its largest is {float(volume.data.max()):g})",
            element="seeds",
        )
    chosen = where[:: max(1, int(np.ceil(len(where) / count)))][:count].astype(np.float64)
    return chosen @ volume.index_to_world[:3, :3].T + volume.index_to_world[:3, 3]


def vector_grid_of(vdb_path, grid_name: str | None = None):
    """The vector grid ``grid_name`` (or the file's only one) of a VDB."""
    fields = read_vdb_vectors(vdb_path, grid_name)
    if len(fields) > 1:
        names = ", ".join(f.field_name for f in fields)
        raise VolVizError(f"holds several vector grids ({names}); name one", path=vdb_path, element="vector grid")
    return fields[0]


def speed_tf(lines, look: LineLook) -> TransferFunction:
    if look.tf is not None:
        return look.tf
    speeds = np.concatenate([line.speed for line in lines])
    lo, hi = float(speeds.min()), float(speeds.max())
    span = (lo, hi if hi > lo else lo + 1.0)
    if look.colors is not None:
        return TransferFunction(span, tuple(look.colors), ((0.0, 1.0), (1.0, 1.0)))
    return preset("viridis", span, 1.0)


def line_attributes(lines, look: LineLook) -> dict:
    """Per point (over every line in order): position, speed, arc, color (RGBA), radius."""
    tf = speed_tf(lines, look)
    speed = np.concatenate([line.speed for line in lines])
    rgb = tf.color_at(tf.normalise(speed))
    radius = np.full(len(speed), look.radius)
    if look.by_speed:
        top = max(float(speed.max()), 1e-300)
        radius = look.radius * (look.thinnest + (1 - look.thinnest) * speed / top)
    return {
        "position": np.concatenate([line.points for line in lines]),
        SPEED: speed,
        ARC: np.concatenate([line.arc for line in lines]),
        COLOR: np.concatenate([rgb, np.ones((len(speed), 1))], axis=1),
        "radius": radius,
    }


def emission_material():
    """The emission material of the lines and glyphs: their ``line_color`` attribute."""
    import bpy

    material = bpy.data.materials.get(MATERIAL_NAME)
    if material is not None:
        return material
    material = bpy.data.materials.new(MATERIAL_NAME)  # with a node tree (Blender 5)
    tree = material.node_tree
    tree.nodes.clear()
    attribute = tree.nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = COLOR
    attribute.attribute_type = "GEOMETRY"
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    tree.links.new(attribute.outputs["Color"], emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], output.inputs["Surface"])
    attribute.location, emission.location, output.location = (-400, 0), (-150, 0), (100, 0)
    return material


def scalars_along(vdb_path, lines) -> dict:
    """Every scalar grid of a VDB sampled (trilinearly, as the preview samples) at the lines'
    points, in the VDB's coordinates: name -> (points,) float32, the lines in order; the
    lines lie inside the box, a point outside any grid's box reads 0."""
    from ...core.probing import probe

    if not lines:
        return {}
    points = np.concatenate([line.points for line in lines])
    scalars = {}
    for volume in read_vdb(vdb_path):
        if volume.field_name in OWN_ATTRIBUTES:
            continue
        values = probe(volume, points)
        scalars[volume.field_name] = np.nan_to_num(values, nan=0.0).astype(np.float32)
    return scalars


def make_streamlines_object(
    collection, name: str, lines, look: LineLook, matrix_world=None, record=None, scalars=None
):  # fmt: skip
    """A Curves object of ``lines`` (in its local coordinates), linked to ``collection``, with
    what made it (``record``, a dict) under STREAMLINES_KEY: the VolViz engine draws the
    objects that have it. ``scalars``: more per-point attributes (``scalars_along``; for
    shaders, Geometry Nodes and exporters). All or nothing."""
    import bpy

    lines = [line for line in lines if len(line.points) >= 2]
    if not lines:
        raise VolVizError("no streamline has two points (every seed is outside the field or at rest)",
                          element="streamlines")  # fmt: skip
    attributes = line_attributes(lines, look)
    curves = bpy.data.hair_curves.new(name)
    made = [curves]
    try:
        curves.add_curves([len(line.points) for line in lines])
        curves.attributes["position"].data.foreach_set("vector", attributes["position"].astype(np.float32).ravel())
        for key, kind in ((SPEED, "FLOAT"), (ARC, "FLOAT"), ("radius", "FLOAT"), (COLOR, "FLOAT_COLOR")):
            layer = curves.attributes.get(key) or curves.attributes.new(key, kind, "POINT")
            values = attributes[key].astype(np.float32).ravel()
            layer.data.foreach_set("color" if kind == "FLOAT_COLOR" else "value", values)
        for key, values in (scalars or {}).items():
            layer = curves.attributes.new(key, "FLOAT", "POINT")
            layer.data.foreach_set("value", np.asarray(values, dtype=np.float32))
        curves.materials.append(emission_material())
        obj = bpy.data.objects.new(name, curves)
        made.append(obj)
        return link_made(obj, collection, STREAMLINES_KEY, record, matrix_world)
    except BaseException:
        discard(made)
        raise


def scalar_grid_of(volume_obj, grid_name: str):
    """A scalar grid of the volume object's VDB, in the VDB's placement, for threshold seeds."""
    import bpy

    return read_vdb(Path(bpy.path.abspath(volume_obj.data.filepath)), grid_name)[0]


def is_streamlines(obj) -> bool:
    return obj.type == "CURVES" and STREAMLINES_KEY in obj and COLOR in obj.data.attributes


def drawn_lines(obj) -> list:
    """(points (M, 3) world, colours (M, 4), radius) per curve of a streamlines object, as
    ``gpu_shaders.polylines.draw_polylines`` draws them (the radius: the curves' median)."""
    curves = obj.data
    count = len(curves.points)
    position = np.empty(3 * count, np.float32)
    curves.attributes["position"].data.foreach_get("vector", position)
    colour = np.empty(4 * count, np.float32)
    curves.attributes[COLOR].data.foreach_get("color", colour)
    radius = np.full(count, 0.01, np.float32)
    if "radius" in curves.attributes:
        curves.attributes["radius"].data.foreach_get("value", radius)
    matrix = np.array(obj.matrix_world, dtype=np.float64)
    world = position.reshape(-1, 3) @ matrix[:3, :3].T + matrix[:3, 3]
    scale = float(np.cbrt(abs(np.linalg.det(matrix[:3, :3])))) or 1.0
    colour = colour.reshape(-1, 4)
    lines = []
    for curve in curves.curves:
        part = slice(curve.first_point_index, curve.first_point_index + curve.points_length)
        lines.append((world[part], colour[part], float(np.median(radius[part])) * scale))
    return lines
