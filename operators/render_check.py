"""Render > Check Against Mitsuba: the operator (the check is ``addon.bridge.render_check``)."""

from __future__ import annotations

import bpy

from ..addon.bridge.render_check import check_steps
from ..addon.ui.stepped_operator import SteppedOperator
from ..core import defaults
from ..core.progress import staged
from ..reference.mitsuba_render import mitsuba_missing


class VOLVIZ_OT_reference_check(SteppedOperator, bpy.types.Operator):
    """Render the current frame with Cycles and Mitsuba several times and test that they agree
    within noise (Esc cancels)"""

    bl_idname = "volviz.reference_check"
    bl_label = "Check Against Mitsuba"
    cancel_message = "Reference check cancelled; nothing written"
    spp: bpy.props.IntProperty(
        name="Samples", description="Samples per pixel of each render", min=1, default=defaults.CHECK_SPP
    )
    runs: bpy.props.IntProperty(
        name="Runs",
        description="Independent renders per renderer (the fewest, with Detect)",
        min=3,
        default=defaults.CHECK_RUNS,
    )
    detect: bpy.props.FloatProperty(
        name="Detect",
        description="Add runs until a bias of the image mean this large (a fraction: 0.01 is 1 %) would be seen; "
        "0 renders exactly Runs",
        min=0.0,
        max=0.5,
        default=defaults.CHECK_DETECT_BIAS,
        precision=3,
    )
    max_runs: bpy.props.IntProperty(
        name="Max Runs", description="Most renders per renderer", min=3, default=defaults.CHECK_MAX_RUNS
    )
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
        steps = check_steps(
            bpy.context.scene,
            self.spp,
            self.runs,
            bpy.path.abspath(self.directory),
            detect=self.detect or None,
            max_runs=self.max_runs,
        )
        self._steps = staged(steps, "check")

    def _finish(self, context, report):
        verdict = {
            "PASS": "agree within noise",
            "FAIL": "DIFFER beyond noise",
            "INCONCLUSIVE": f"agree, but the noise hides biases under {100 * report['detectable_bias']:.2f} %",
        }[report["verdict"]]
        against = "volviz_ea" if "volviz_ea.exr" in report["outputs"] else "Mitsuba"
        self.report(
            {"INFO" if report["verdict"] == "PASS" else "WARNING"},
            f"Cycles and {against} {verdict}; see {report['outputs']['report.md']}",
        )


classes = (VOLVIZ_OT_reference_check,)
