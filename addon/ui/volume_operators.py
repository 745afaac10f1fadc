"""What the operators on the active VolViz volume share: their poll, removing one item of a
list setting by its index, and making meshes that Cycles and EEVEE render."""

from ...core.errors import VolVizError
from ..bridge.volume_object import active_volume


class OnActiveVolume:
    """Operators on the active VolViz volume, undoable: available only while there is one."""

    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return active_volume(context) is not None


class RemoveByIndex(OnActiveVolume):
    """Remove item ``index`` of the active volume's ``volviz.<collection>`` list (called
    ``noun`` in the report), then ``after_remove(obj)``. Subclasses declare ``index``."""

    collection = ""
    noun = ""

    def after_remove(self, obj) -> None:
        pass

    def execute(self, context):
        obj = context.active_object
        items = getattr(obj.volviz, self.collection)
        if self.index >= len(items):
            self.report({"ERROR"}, f"no {self.noun} {self.index} to remove")
            return {"CANCELLED"}
        items.remove(self.index)
        self.after_remove(obj)
        return {"FINISHED"}


class MeshesForRenders(OnActiveVolume):
    """Make meshes of what the preview draws (``make(obj)`` returns the report), hiding the
    volume in renders when ``hide_volume`` is on; a refusal is reported and changes nothing.
    Subclasses declare ``hide_volume``."""

    def make(self, obj) -> str:
        raise NotImplementedError

    def execute(self, context):
        obj = context.active_object
        try:
            message = self.make(obj)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        if self.hide_volume:
            obj.hide_render = True
        self.report({"INFO"}, message)
        return {"FINISHED"}
