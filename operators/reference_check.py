"""Render > Check Against Mitsuba: the operator (the check is ``addon.reference_check``)."""

from __future__ import annotations

import bpy

from ..addon.reference_check import check_steps
from ..addon.stepped_operator import SteppedOperator
from ..core.progress import staged
from ..reference.mitsuba_render import mitsuba_missing


class VOLVIZ_OT_reference_check(SteppedOperator, bpy.types.Operator):
    """Render the current frame with Cycles and Mitsuba several times and test that they agree
    within noise (Esc cancels)"""

    bl_idname = "volviz.reference_check"
    bl_label = "Check Against Mitsuba"
    cancel_message = "Reference check cancelled; nothing written"
    spp: bpy.props.IntProperty(name="Samples", description="Samples per pixel of each render", min=1, default=32)
    runs: bpy.props.IntProperty(name="Runs", description="Independent renders per renderer", min=3, default=4)
    directory: bpy.props.StringProperty(
        name="Output", description="Folder for the images and the report", subtype="DIR_PATH", default="//volviz_check"
    )

    @classmethod
    def poll(cls, context):
        missing = mitsuba_missing()
        if missing is not None:
            cls.poll_message_set(missing)
        return missing is None

    def _start(self):
        steps = check_steps(bpy.context.scene, self.spp, self.runs, bpy.path.abspath(self.directory))
        self._steps = staged(steps, "check")

    def _finish(self, context, report):
        verdict = "agree within noise" if report["passed"] else "DIFFER beyond noise"
        against = "volviz_ea" if "volviz_ea.exr" in report["outputs"] else "Mitsuba"
        self.report(
            {"INFO" if report["passed"] else "WARNING"},
            f"Cycles and {against} {verdict}; see {report['outputs']['report.md']}",
        )


classes = (VOLVIZ_OT_reference_check,)
