"""Add Streamlines: lines through the active volume's vector grid from seeds placed in the
scene, as a Curves object that Cycles and EEVEE render (``addon.bridge.streamline_curves``).
Modal with a progress bar; Esc cancels and makes nothing."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.bridge.grid_target import BACKEND_ITEMS
from ..addon.bridge.resample_passes import streamline_pass
from ..addon.bridge.streamline_curves import (
    LineLook,
    make_streamlines_object,
    scalar_grid_of,
    scalars_along,
    seeds_above,
    seeds_of_points,
    seeds_on_empty,
    vector_grid_of,
)
from ..addon.bridge.tf_settings import transfer_function_of
from ..addon.bridge.volume_object import active_volume
from ..addon.ui.stepped_operator import SteppedOperator
from ..core import defaults
from ..core.errors import VolVizError
from ..core.streamlines import StreamlineSettings, joined_both_ways, reversed_field

SEED_ITEMS = [
    ("plane", "Plane (Empty)", "Count x count seeds over the Empty's local XY square (its display size)"),
    ("line", "Line (Empty)", "Count seeds along the Empty's local X axis (its display size)"),
    ("points", "Points (Object)", "A seed at each vertex of a mesh or point of a point cloud"),
    ("threshold", "Above a Value", "Up to count seeds spread over the voxels where a scalar grid exceeds a value"),
]


def seeds_in_scene(kind: str, seed_object: str, count: int, obj, matrix, threshold_grid="", threshold=0.0):
    """World seeds: on an Empty (plane, line), at an object's points, or above a value of the
    volume ``obj``'s scalar grid (placed by ``matrix``, its world matrix)."""
    if kind == "threshold":
        volume = scalar_grid_of(obj, threshold_grid or obj.volviz.field_name)
        local = seeds_above(volume, threshold, count)
        return local @ matrix[:3, :3].T + matrix[:3, 3]
    seed = bpy.data.objects.get(seed_object)
    if seed is None:
        raise VolVizError(f"no object named {seed_object!r} to seed from", element="seeds")
    if kind == "points":
        return seeds_of_points(seed)
    if seed.type != "EMPTY":
        raise VolVizError(f"{seed.name!r} is a {seed.type.lower()}, not an Empty", element="seeds")
    return seeds_on_empty(seed, kind, count)


class VOLVIZ_OT_add_streamlines(SteppedOperator, bpy.types.Operator):
    """Trace streamlines through the active volume's vector grid (RK4, adaptive step) from seeds
    on an Empty, an object's points or where a field is high; a Curves object Cycles and EEVEE render"""

    bl_idname = "volviz.add_streamlines"
    bl_label = "Add Streamlines"
    bl_options = {"REGISTER", "UNDO"}
    cancel_message = "Streamlines cancelled; nothing made"

    seeds: bpy.props.EnumProperty(name="Seeds", items=SEED_ITEMS, default="plane")
    seed_object: bpy.props.StringProperty(name="Seed Object", description="The Empty or the object seeding the lines")
    count: bpy.props.IntProperty(name="Count", description="Seeds per side (plane), along (line), or at most "
                                 "(above a value)", min=1, max=100_000, default=8)  # fmt: skip
    threshold_grid: bpy.props.StringProperty(name="Field", description="The scalar grid for seeds above a value "
                                             "(default: the volume's shown field)")  # fmt: skip
    threshold: bpy.props.FloatProperty(name="Value", description="Seeds where the field exceeds this", default=0.0)
    vector_grid: bpy.props.StringProperty(name="Vector Grid", description="The vector grid (default: the only one)")
    tolerance: bpy.props.FloatProperty(name="Tolerance", description="Local error a step may make (world units)",
                                       min=1e-12, default=1e-5, precision=8)  # fmt: skip
    step: bpy.props.FloatProperty(name="First Step", description="World length of the first step (0: a voxel)",
                                  min=0.0, default=0.0)  # fmt: skip
    max_length: bpy.props.FloatProperty(name="Max Length", description="Longest line (0: no limit)", min=0.0)
    max_steps: bpy.props.IntProperty(name="Max Steps", min=1, max=1_000_000, default=2000)
    both_ways: bpy.props.BoolProperty(name="Both Ways", description="Trace upstream too, joined at the seed")
    radius: bpy.props.FloatProperty(name="Radius", description="Tube radius (0: half a voxel)", min=0.0)
    radius_by_speed: bpy.props.BoolProperty(name="Radius by Speed", description="Thicker where the flow is faster")
    backend: bpy.props.EnumProperty(
        name="Backend",
        description="Where to trace (the GPU pass is float32: a tolerance it cannot hold is traced on the CPU)",
        items=BACKEND_ITEMS,
        default=defaults.BACKEND,
    )

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None

    def _start(self):
        obj = active_volume(bpy.context)
        self._volume = obj
        matrix = np.array(obj.matrix_world, dtype=np.float64)
        field = vector_grid_of(bpy.path.abspath(obj.data.filepath), self.vector_grid or None)
        voxel = min(field.voxel_size)
        colors = transfer_function_of(obj.volviz).color_points  # the lines in the volume's colour map
        look = LineLook(radius=self.radius or 0.5 * voxel, by_speed=self.radius_by_speed, colors=colors)
        self._field, self._look = field, look
        settings = StreamlineSettings.on_grid(
            field, tolerance=self.tolerance, step=self.step, max_length=self.max_length, max_steps=self.max_steps
        )
        seeds = seeds_in_scene(
            self.seeds, self.seed_object, self.count, obj, matrix, self.threshold_grid, self.threshold
        )
        local = seeds @ np.linalg.inv(matrix)[:3, :3].T + np.linalg.inv(matrix)[:3, 3]
        self._settings, self._notes = settings, []
        self._steps = self._both(streamline_pass(self.backend, self._notes), field, local, settings)

    def _both(self, trace_steps, field, seeds, settings):
        ahead = yield from trace_steps(field, seeds, settings)
        if not self.both_ways:
            return ahead
        behind = yield from trace_steps(reversed_field(field), seeds, settings)
        return joined_both_ways(ahead, behind)

    def _finish(self, context, lines):
        obj = self._volume
        record = {
            "volume": obj.name,
            "vector_grid": self._field.field_name,
            "seeds": self.seeds,
            "seed_object": self.seed_object,
            "count": self.count,
            "tolerance": self._settings.tolerance,
            "max_steps": self._settings.max_steps,
            "both_ways": self.both_ways,
            "backend": self.backend,
        }
        scalars = scalars_along(bpy.path.abspath(obj.data.filepath), [line for line in lines if len(line.points) >= 2])
        make_streamlines_object(
            context.collection, f"{obj.name} streamlines", lines, self._look, obj.matrix_world.copy(), record, scalars
        )
        points = sum(len(line.points) for line in lines)
        notes = "; ".join(self._notes)
        self.report({"INFO"}, f"{len(lines)} streamlines ({points} points) through {self._field.field_name!r}"
                    + (f" ({notes})" if notes else ""))  # fmt: skip


classes = (VOLVIZ_OT_add_streamlines,)
