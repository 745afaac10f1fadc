"""A mixin for operators whose work is a generator of ``(stage, done, total)`` steps.

In a UI session ``execute`` (which the file browser calls) starts a timer and runs
one step per tick: a progress bar, Esc cancels, Blender stays responsive. In the
background (scripts, tests, the command line) it runs every step at once. Either
way, a VolVizError is reported and cancels, and nothing is made before the last
step: the subclass's ``_start`` creates ``self._steps``, ``_finish(context, result)``
makes the Blender data from the generator's return value.
"""

from __future__ import annotations

import bpy

from ...core.errors import VolVizError
from ...core.progress import run_steps


class SteppedOperator:
    cancel_message = "Cancelled; nothing made"

    def _start(self):
        raise NotImplementedError

    def _finish(self, context, result):
        raise NotImplementedError

    def execute(self, context):
        if context.window is not None and not bpy.app.background:
            return self._start_modal(context)
        try:
            self._start()
            self._finish(context, run_steps(self._steps))
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        except Exception as err:  # a library's error no reader turned into a VolVizError
            self._report_unexpected(err)
            return {"CANCELLED"}
        return {"FINISHED"}

    def _report_unexpected(self, err: Exception) -> None:
        """An error report naming the file (not a traceback in the user's face); the traceback
        goes to the console for a bug report. Nothing was made: ``_finish`` removes what it made."""
        import traceback

        traceback.print_exc()
        where = getattr(self, "filepath", "") or ""
        self.report({"ERROR"}, f"{where + ': ' if where else ''}unexpected {type(err).__name__}: {err}")

    def _start_modal(self, context):
        try:
            self._start()
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        context.window_manager.progress_begin(0, 100)
        self._timer = context.window_manager.event_timer_add(0.01, window=context.window)
        context.window_manager.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _stop(self, context):
        context.window_manager.event_timer_remove(self._timer)
        context.window_manager.progress_end()
        self._steps.close()  # a cancelled generator's own clean-up (GPU passes, open files) runs now

    def modal(self, context, event):
        if event.type == "ESC":
            self._stop(context)
            self.report({"INFO"}, self.cancel_message)
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            _stage, done, total = next(self._steps)
            context.window_manager.progress_update(int(100 * done / max(total, 1)))
        except StopIteration as finished:
            self._stop(context)
            try:
                self._finish(context, finished.value)
            except VolVizError as err:
                self.report({"ERROR"}, str(err))
                return {"CANCELLED"}
            return {"FINISHED"}
        except VolVizError as err:
            self._stop(context)
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        except Exception as err:  # as in execute
            self._stop(context)
            self._report_unexpected(err)
            return {"CANCELLED"}
        return {"RUNNING_MODAL"}
