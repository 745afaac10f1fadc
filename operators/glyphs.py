"""Add Glyphs: arrows along the active volume's vector grid (every stride-th vertex), or on
the points of an object that carry a vector attribute (SPH particles and their velocities),
scaled and coloured by the magnitude (``addon.bridge.glyphs``)."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.bridge.glyphs import grid_samples, make_glyphs_object
from ..addon.bridge.streamline_curves import vector_grid_of
from ..addon.bridge.volume_object import active_volume
from ..core.errors import VolVizError


def point_vectors(obj, attribute: str):
    """(points, vectors) in the object's local coordinates, from a mesh's vector attribute."""
    mesh = obj.data
    layer = mesh.attributes.get(attribute) if obj.type == "MESH" else None
    if layer is None or layer.data_type != "FLOAT_VECTOR" or layer.domain != "POINT":
        vectors = [
            a.name for a in getattr(mesh, "attributes", []) if a.data_type == "FLOAT_VECTOR" and a.domain == "POINT"
        ]
        vectors = [v for v in vectors if v != "position"]
        known = ", ".join(vectors) or "none"
        raise VolVizError(f"{obj.name!r} has no point vector attribute {attribute!r} (has: {known})", element="glyphs")
    count = len(mesh.vertices)
    points, vectors = np.empty(3 * count), np.empty(3 * count)
    mesh.vertices.foreach_get("co", points)
    layer.data.foreach_get("vector", vectors)
    return points.reshape(-1, 3), vectors.reshape(-1, 3)


class VOLVIZ_OT_add_glyphs(bpy.types.Operator):
    """Arrows along a vector field: on the active volume's vector grid or on an object's points"""

    bl_idname = "volviz.add_glyphs"
    bl_label = "Add Glyphs"
    bl_options = {"REGISTER", "UNDO"}

    source: bpy.props.EnumProperty(
        name="On",
        items=[
            ("grid", "Grid", "Every stride-th vertex of the active volume's vector grid"),
            ("points", "Points", "The points of an object with a vector attribute (particles)"),
        ],  # fmt: skip
        default="grid",
    )
    vector_grid: bpy.props.StringProperty(name="Vector Grid", description="The grid (default: the only one)")
    points_object: bpy.props.StringProperty(name="Points", description="The object whose points carry the vectors")
    attribute: bpy.props.StringProperty(name="Attribute", description="Its vector attribute", default="velocity")
    stride: bpy.props.IntProperty(name="Stride", description="Every stride-th vertex or point", min=1, default=4)
    max_count: bpy.props.IntProperty(name="Max Arrows", min=1, max=10_000_000, default=20_000)
    length: bpy.props.FloatProperty(name="Length", description="The longest arrow (0: the stride's spacing)", min=0.0)

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None or context.active_object is not None

    def execute(self, context):
        try:
            obj = self._make(context)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{len(obj.data.vertices)} arrows in {obj.name!r}")
        return {"FINISHED"}

    def _make(self, context):
        if self.source == "points":
            seed = bpy.data.objects.get(self.points_object)
            if seed is None:
                raise VolVizError(f"no object named {self.points_object!r}", element="glyphs")
            points, vectors = point_vectors(seed, self.attribute)
            step = max(1, self.stride, int(np.ceil(len(points) / self.max_count)))
            points, vectors = points[::step], vectors[::step]
            spacing = float(np.cbrt(np.prod(np.ptp(points, axis=0) + 1e-30) / max(len(points), 1)))
            record = {"points": seed.name, "attribute": self.attribute, "stride": step}
            return make_glyphs_object(context.collection, f"{seed.name} glyphs", points, vectors,
                                      length=self.length or spacing, matrix_world=seed.matrix_world.copy(),
                                      record=record)  # fmt: skip
        volume = active_volume(context)
        if volume is None:
            raise VolVizError("glyphs on a grid need an active VolViz volume", element="glyphs")
        field = vector_grid_of(bpy.path.abspath(volume.data.filepath), self.vector_grid or None)
        points, vectors, stride = grid_samples(field, self.stride, self.max_count)
        spacing = stride * min(field.voxel_size)
        record = {"volume": volume.name, "vector_grid": field.field_name, "stride": stride}
        return make_glyphs_object(context.collection, f"{volume.name} glyphs", points, vectors,
                                  length=self.length or spacing, matrix_world=volume.matrix_world.copy(),
                                  record=record)  # fmt: skip


classes = (VOLVIZ_OT_add_glyphs,)
