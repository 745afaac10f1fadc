"""Add Pathlines: particles carried by the active volume movie's vector steps, frame by frame,
as an animated point cloud Cycles and EEVEE render (``addon.bridge.pathline_points``).
Modal with a progress bar; Esc cancels and makes nothing."""

from __future__ import annotations

import bpy
import numpy as np

from ..addon.bridge.pathline_points import frame_times, make_pathline_points, movie_frames, movie_vectors
from ..addon.bridge.volume_object import active_volume
from ..addon.ui.stepped_operator import SteppedOperator
from ..core.pathlines import pathline_steps
from .streamlines import SEED_ITEMS, seeds_in_scene


class VOLVIZ_OT_add_pathlines(SteppedOperator, bpy.types.Operator):
    """Carry particles through the active volume movie's vector steps (RK4 in time, the steps
    blended between frames): an animated point cloud from seeds on an Empty or an object's points"""

    bl_idname = "volviz.add_pathlines"
    bl_label = "Add Pathlines"
    bl_options = {"REGISTER", "UNDO"}
    cancel_message = "Pathlines cancelled; nothing made"

    seeds: bpy.props.EnumProperty(name="Seeds", items=SEED_ITEMS[:3], default="plane")
    seed_object: bpy.props.StringProperty(name="Seed Object", description="The Empty or the object seeding them")
    count: bpy.props.IntProperty(name="Count", description="Seeds per side (plane) or along (line)", min=1,
                                 max=100_000, default=10)  # fmt: skip
    vector_grid: bpy.props.StringProperty(name="Vector Grid", description="The grid (default: the only one)")
    substeps: bpy.props.IntProperty(name="Substeps", description="RK4 steps a frame", min=1, max=256, default=4)
    radius: bpy.props.FloatProperty(name="Radius", description="Point radius (0: half a voxel)", min=0.0)

    @classmethod
    def poll(cls, context):
        obj = active_volume(context)
        return obj is not None and obj.data.is_sequence

    def _start(self):
        obj = active_volume(bpy.context)
        self._volume = obj
        self._frames = movie_frames(obj)
        fields = movie_vectors(obj, self._frames, self.vector_grid or None)
        matrix = np.array(obj.matrix_world, dtype=np.float64)
        seeds = seeds_in_scene(self.seeds, self.seed_object, self.count, obj, matrix)
        inverse = np.linalg.inv(matrix)
        local = seeds @ inverse[:3, :3].T + inverse[:3, 3]
        times = frame_times(obj, self._frames)
        self._radius = self.radius or 0.5 * min(fields[0].voxel_size)
        self._grid = fields[0].field_name
        self._steps = pathline_steps(fields, times, local, times, self.substeps)

    def _finish(self, context, paths):
        obj = self._volume
        record = {"volume": obj.name, "vector_grid": self._grid, "seeds": self.seeds, "substeps": self.substeps}
        where = {"radius": self._radius, "matrix_world": obj.matrix_world.copy(), "record": record}
        made = make_pathline_points(context.collection, f"{obj.name} pathlines", paths, self._frames, **where)
        left = int((~paths.alive[-1]).sum())
        note = f"; {left} left the box" if left else ""
        self.report(
            {"INFO"}, f"{paths.positions.shape[1]} particles over {len(self._frames)} frames in {made.name!r}{note}"
        )


classes = (VOLVIZ_OT_add_pathlines,)
