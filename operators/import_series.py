"""File > Import > Volume Series: bake a time series to an OpenVDB sequence and play it.

The UI face of ``./volviz bake``: pick one file of the series (a numbered file, a .pvd,
an XDMF or Exodus file holding its steps), the steps are converted once into
``NAME_####.vdb`` (cached by content and settings in ``bake.json``, as the command
does), with a progress bar and Esc; at the end one Volume object plays the sequence,
step k at frame start + k * stride, and the scene's frame range covers it. An error
or Esc makes nothing in the scene (the files baked so far stay: they are the cache a
rerun resumes from).
"""

from __future__ import annotations

import bpy

from ..addon.bridge.grid_target import GridTargetProperties
from ..addon.bridge.import_series import bake_steps, make_volume_sequences
from ..addon.ui.import_dialog import ImportDialog
from ..addon.ui.output_paths import series_output
from ..addon.ui.stepped_operator import SteppedOperator
from ..core.bake_options import BakeOptions
from ..core.errors import VolVizError
from ..core.progress import staged


class VOLVIZ_OT_import_series(SteppedOperator, GridTargetProperties, ImportDialog, bpy.types.Operator):
    """Bake a time series (grids, particles or an FE mesh) to an OpenVDB sequence and play it (Esc cancels)"""

    bl_idname = "volviz.import_series"
    bl_label = "Import Volume Series (VolViz)"
    cancel_message = "Series import cancelled; nothing made (the steps baked so far are kept as a cache)"
    bl_options = {"REGISTER", "UNDO"}
    filename_ext = ""
    filter_glob: bpy.props.StringProperty(default="*", options={"HIDDEN"})
    kind: bpy.props.EnumProperty(
        name="Kind",
        description="What the files hold",
        items=[
            ("AUTO", "From Extension", "Grids, particles or meshes by the file extension"),
            ("grid", "Grids", "3D grids (VDB, NRRD, NIfTI, TIFF, NumPy, ...)"),
            ("particles", "Particles", "SPH particles, resampled to a grid"),
            ("mesh", "FE Mesh", "Finite-element meshes, scan-converted to a grid"),
        ],
    )
    fields: bpy.props.StringProperty(name="Fields", description="Comma-separated fields (empty: the default)")
    stride: bpy.props.IntProperty(
        name="Frames per Step",
        description="Slow motion: frames per time step, those between interpolated linearly",
        min=1,
        max=1000,
        default=1,
    )
    frame_start: bpy.props.IntProperty(name="Start Frame", description="The frame showing the first step", default=1)
    out_folder: bpy.props.StringProperty(
        name="Bake Folder",
        description="Where the .vdb sequence goes (empty: <name>_vdb in //volviz/ beside the saved .blend, else in "
        "the cache folder of the add-on's Preferences); a second bake there converts only what changed",
        subtype="DIR_PATH",
    )
    set_frame_range: bpy.props.BoolProperty(
        name="Set Frame Range", description="Make the scene's frame range the sequence's", default=True
    )

    def _start(self):
        if not self.filepath:
            raise VolVizError("no file chosen", element="series")
        self._out = series_output(self.filepath, self.out_folder)
        options = BakeOptions(
            fields=tuple(f.strip() for f in self.fields.split(",") if f.strip()) or None,
            backend=self.backend,
            **self.grid_options(),
        )
        kind = None if self.kind == "AUTO" else self.kind
        steps = bake_steps(self.filepath, self._out, kind=kind, options=options, stride=self.stride)
        self._steps = staged(steps, "bake")

    def _finish(self, context, result):
        objects = make_volume_sequences(context.collection, result, frame_start=self.frame_start)
        if self.set_frame_range:
            context.scene.frame_start = self.frame_start
            context.scene.frame_end = self.frame_start + len(result.files) - 1
        for other in context.selected_objects:
            other.select_set(False)
        for obj in objects:
            obj.select_set(True)
        context.view_layer.objects.active = objects[0]
        self.make_render_ready(context)
        self.report(
            {"INFO"},
            f"{len(result.files)} frames in {self._out}: {len(result.converted)} steps converted, "
            f"{len(result.cached)} up to date",
        )


classes = (VOLVIZ_OT_import_series,)


def menu_import(self, context):
    self.layout.operator(VOLVIZ_OT_import_series.bl_idname, text="Volume Series")
