"""The transfer function in Blender's own widgets: a ColorRamp for the colour and a
curve for the relative extinction (times Max Extinction), drawn in the panel with
``template_color_ramp`` and ``template_curve_mapping`` on the hidden node group
``addon.bridge.tf_widgets`` keeps per volume. The object's colour and extinction points stay
the one source of truth; ``reconcile`` keeps the two in step:

- the widgets were edited (their state differs from the one last written or read):
  their colour and extinction become the points, and the preview's LUT, the
  Cycles/EEVEE material, the isosurface and slice meshes follow;
- the points changed elsewhere (a preset, a TF file, a typed row): the widgets are
  rewritten from them.

A colour map's 256 entries stay in the points until the ramp (which shows 32 of them)
is edited. Edits reach ``reconcile`` from the depsgraph update that a widget's change
causes (``depsgraph_update_post``) and, for edits that cause none, from the panel's next
redraw, which schedules it on a timer (a draw callback may not write data).
"""

from __future__ import annotations

import bpy

from ...core.color_ramp_fit import MAX_RAMP_STOPS
from ..bridge import isosurface_mesh, object_material, slice_meshes, tf_settings
from ..bridge.tf_widgets import editor_signature, nodes_of, points_signature, read_editor, remember, write_editor
from ..bridge.volume_object import is_volviz_volume


def refresh_derived(obj) -> None:
    """Everything the TF drives: the material (the preview compares TFs at each draw),
    the isosurface mesh's colour and the slice planes."""
    object_material.refresh_material(obj)
    isosurface_mesh.sync(obj)
    slice_meshes.sync(obj)


def editable(obj) -> bool:
    settings = obj.volviz
    return obj.type == "VOLUME" and settings.is_volume and not settings.is_labels and not settings.use_bands


def reconcile(obj, points_too: bool = True) -> str | None:
    """Bring the points and the widgets into step; which side moved ('editor', 'points')
    or None. ``points_too`` False: look at the widgets only (the depsgraph handler's case,
    which runs on every update: points change through ``after_edit``)."""
    if not editable(obj) or nodes_of(obj) is None:
        return None
    settings = obj.volviz
    seen_editor, _, seen_points = settings.tf_editor_state.partition("\n")
    if editor_signature(obj) != seen_editor:
        colors, extinction = read_editor(obj)
        with tf_settings.bulk_edit():
            tf_settings.fill_points(settings, colors, extinction)
            tf_settings.label_preset(settings)  # edited: Custom
        remember(obj)
        refresh_derived(obj)
        return "editor"
    if points_too and points_signature(settings) != seen_points:
        write_editor(obj)
        return "points"
    return None


def after_edit(obj) -> None:
    """Once the points (or the range, the style, ...) changed: widgets and everything the
    TF drives follow."""
    if reconcile(obj) != "editor":
        refresh_derived(obj)


def reconcile_all(points_too: bool = True) -> None:
    for obj in bpy.data.objects:
        if is_volviz_volume(obj) and obj.volviz.tf_editor is not None:
            reconcile(obj, points_too)


@bpy.app.handlers.persistent
def _on_depsgraph_update(scene, depsgraph) -> None:
    """Every depsgraph update (a frame change, a moved object, a widget edit): only the
    widgets' cheap fingerprint is compared here."""
    if not tf_settings.in_bulk_edit():
        reconcile_all(points_too=False)


def _timer() -> None:
    reconcile_all()
    return None  # once


def schedule_reconcile(obj) -> None:
    """From a draw callback: reconcile soon, outside it, when the widgets moved."""
    if nodes_of(obj) is None or not editable(obj):
        return
    seen_editor, _, seen_points = obj.volviz.tf_editor_state.partition("\n")
    if editor_signature(obj) != seen_editor or points_signature(obj.volviz) != seen_points:
        if not bpy.app.timers.is_registered(_timer):
            bpy.app.timers.register(_timer, first_interval=0.0)


def draw(layout, obj) -> None:
    """The ramp and the curve, or a button making them (volumes from older files)."""
    nodes = nodes_of(obj)
    if nodes is None:
        layout.operator("volviz.tf_editor", icon="COLOR")
        return
    ramp, curve = nodes
    schedule_reconcile(obj)
    layout.label(text="Colour")
    layout.template_color_ramp(ramp, "color_ramp", expand=True)
    n_colors = len(obj.volviz.color_points)
    if n_colors > MAX_RAMP_STOPS and ramp.color_ramp.interpolation == "LINEAR":
        layout.label(text=f"The ramp shows {len(ramp.color_ramp.elements)} of {n_colors} points", icon="INFO")
    layout.label(text="Extinction (relative to Max)")
    layout.template_curve_mapping(curve, "mapping")


def register() -> None:
    if _on_depsgraph_update not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_on_depsgraph_update)


def unregister() -> None:
    if _on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_on_depsgraph_update)
    if bpy.app.timers.is_registered(_timer):
        bpy.app.timers.unregister(_timer)
