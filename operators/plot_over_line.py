"""Plot Over Line: the active volume's field along the segment between two objects (Empties,
usually), written as a PNG plot with axes and units and a CSV beside it (ParaView's Plot Over
Line), sampled as the preview samples, in world coordinates."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import bpy
import numpy as np

from ..addon.bridge.vdb_read import read_vdb
from ..addon.bridge.volume_object import active_volume
from ..core.errors import VolVizError
from ..core.probing import line_profile
from ..core.profile_plot import plot_profile


def profile_between(obj, start_obj, end_obj, samples: int):
    """(the profile, the world's length unit) of VolViz volume ``obj``'s shown field between two
    objects' origins (world), as placed in the scene (the object's matrix over its VDB's)."""
    volume = read_vdb(Path(bpy.path.abspath(obj.data.filepath)), obj.volviz.field_name or None)[0]
    placed = dataclasses.replace(volume, index_to_world=np.array(obj.matrix_world) @ volume.index_to_world)
    start, end = (np.array(o.matrix_world.translation) for o in (start_obj, end_obj))
    return line_profile(placed, start, end, samples), volume.world_unit or "m"


class VOLVIZ_OT_plot_over_line(bpy.types.Operator):
    """Plot the active volume's field between two objects (a PNG with axes and units, a CSV beside it)"""

    bl_idname = "volviz.plot_over_line"
    bl_label = "Plot Over Line"
    bl_options = {"REGISTER"}

    start_object: bpy.props.StringProperty(name="From", description="The object (an Empty) at the line's start")
    end_object: bpy.props.StringProperty(name="To", description="The object (an Empty) at the line's end")
    samples: bpy.props.IntProperty(name="Samples", min=2, max=1_000_000, default=200)
    filepath: bpy.props.StringProperty(
        name="Plot", description="The PNG to write (the CSV beside it, same name)", subtype="FILE_PATH",
        default="//profile.png",
    )  # fmt: skip

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None

    def invoke(self, context, event):
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.prop_search(self, "start_object", bpy.data, "objects")
        layout.prop_search(self, "end_object", bpy.data, "objects")
        layout.prop(self, "samples")
        layout.prop(self, "filepath")

    def execute(self, context):
        obj = active_volume(context)
        try:
            ends = [bpy.data.objects.get(name) for name in (self.start_object, self.end_object)]
            for name, found in zip((self.start_object, self.end_object), ends, strict=True):
                if found is None:
                    raise VolVizError(f"no object named {name!r} to plot from or to", element="Plot Over Line")
            path = Path(bpy.path.abspath(self.filepath))
            if path.suffix.lower() != ".png":
                raise VolVizError("the plot is a .png (the CSV goes beside it)", path=path, element="Plot")
            profile, unit = profile_between(obj, *ends, self.samples)
            plot_profile(profile, path, length_unit=unit)
            path.with_suffix(".csv").write_text(profile.csv())
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        outside = int(np.isnan(profile.values).sum())
        note = f"; {outside} samples outside the grid" if outside else ""
        self.report({"INFO"}, f"{profile.field_name} over {profile.distance[-1]:.4g} along the line: {path}{note}")
        return {"FINISHED"}


classes = (VOLVIZ_OT_plot_over_line,)
