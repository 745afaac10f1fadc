"""The transfer function in Blender's own widgets: a ColorRamp for the colour and a
curve for the relative extinction (times Max Extinction), on data the add-on owns.

Each VolViz volume gets a hidden node group (``.VolViz TF <object>``) holding one
ColorRamp node and one Float Curve node; the panel draws them with
``template_color_ramp`` and ``template_curve_mapping``. The object's colour and
extinction points stay the one source of truth; ``reconcile`` keeps the two in step:

- the widgets were edited (their state differs from the one last written or read):
  their colour and extinction become the points, and the preview's LUT, the
  Cycles/EEVEE material, the isosurface and slice meshes follow;
- the points changed elsewhere (a preset, a TF file, a typed row): the widgets are
  rewritten from them.

A linear RGB ramp's stops and a curve of vector (corner) points are the points
exactly; any other interpolation (ease, B-spline, constant, HSV, smooth handles) is
sampled at 256 positions. A ramp holds at most 32 stops: a colour map's 256 entries
are shown as the 32 that reproduce it best (``core.color_ramp_fit``), and the map
itself stays in the points until the ramp is edited.

Edits reach ``reconcile`` from the depsgraph update that a widget's change causes
(``depsgraph_update_post``) and, for edits that cause none, from the panel's next
redraw, which schedules it on a timer (a draw callback may not write data).
"""

from __future__ import annotations

import bpy
import numpy as np

from ..core.color_ramp_fit import MAX_RAMP_STOPS, fit_stops
from . import isosurface_mesh, slice_meshes, volume_object

PREFIX = ".VolViz TF "  # a leading dot keeps the group out of the Add menus' lists
SAMPLES = 256


def refresh_derived(obj) -> None:
    """Everything the TF drives: the material (the preview compares TFs at each draw),
    the isosurface mesh's colour and the slice planes."""
    volume_object.refresh_material(obj)
    isosurface_mesh.sync(obj)
    slice_meshes.sync(obj)


def editable(obj) -> bool:
    settings = obj.volviz
    return obj.type == "VOLUME" and settings.is_volume and not settings.is_labels and not settings.use_bands


def nodes_of(obj):
    """(ColorRamp node, Float Curve node) of an object's editor, or None."""
    tree = obj.volviz.tf_editor
    if tree is None:
        return None
    ramp = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeValToRGB"), None)
    curve = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeFloatCurve"), None)
    return (ramp, curve) if ramp is not None and curve is not None else None


def ensure_editor(obj):
    """The object's editor node group, made (and filled from the points) when missing."""
    if nodes_of(obj) is None:
        tree = bpy.data.node_groups.new(PREFIX + obj.name, "ShaderNodeTree")
        try:
            tree.nodes.new("ShaderNodeValToRGB").label = "colour"
            tree.nodes.new("ShaderNodeFloatCurve").label = "relative extinction"
            obj.volviz.tf_editor = tree
            write_editor(obj)
        except BaseException:
            obj.volviz.tf_editor = None
            bpy.data.node_groups.remove(tree)
            raise
    return obj.volviz.tf_editor


# -- state signatures -------------------------------------------------------------------------


def _rounded(values) -> str:
    return ",".join(f"{v:.6g}" for v in values)


def editor_signature(obj) -> str:
    ramp, curve = nodes_of(obj)
    cr = ramp.color_ramp
    parts = [cr.interpolation, cr.color_mode, cr.hue_interpolation]
    parts += [_rounded((e.position, *e.color[:3])) for e in cr.elements]
    mapping = curve.mapping
    parts += [mapping.extend] + [f"{p.handle_type}:{_rounded(p.location)}" for p in mapping.curves[0].points]
    return "|".join(parts)


def points_signature(settings) -> str:
    colors = [_rounded((p.position, *p.color)) for p in settings.color_points]
    extinction = [_rounded((p.position, p.extinction)) for p in settings.extinction_points]
    return ";".join(colors) + "#" + ";".join(extinction)


def _remember(obj) -> None:
    obj.volviz.tf_editor_state = editor_signature(obj) + "\n" + points_signature(obj.volviz)


# -- the two directions -----------------------------------------------------------------------


def write_editor(obj) -> None:
    """Show the object's points in its ramp and curve."""
    ramp, curve = nodes_of(obj)
    settings = obj.volviz
    colors = sorted((p.position, tuple(p.color)) for p in settings.color_points) or [(0.0, (1.0, 1.0, 1.0))]
    extinction = sorted((p.position, p.extinction) for p in settings.extinction_points) or [(0.0, 0.0), (1.0, 1.0)]
    cr = ramp.color_ramp
    cr.interpolation, cr.color_mode = "LINEAR", "RGB"
    stops = fit_stops(colors, MAX_RAMP_STOPS)
    elements = cr.elements
    while len(elements) > 1:
        elements.remove(elements[-1])
    elements[0].position, elements[0].color = stops[0][0], (*stops[0][1], 1.0)
    for u, rgb in stops[1:]:
        elements.new(u).color = (*rgb, 1.0)
    mapping = curve.mapping
    mapping.extend = "HORIZONTAL"
    points = mapping.curves[0].points
    while len(points) > 2:
        points.remove(points[-1])
    if len(extinction) == 1:
        extinction = [extinction[0], (1.0, extinction[0][1])] if extinction[0][0] < 1.0 else [(0.0, 0.0), *extinction]
    points[0].location, points[1].location = extinction[0], extinction[-1]
    for u, r in extinction[1:-1]:
        points.new(u, r)
    for point in points:
        point.handle_type = "VECTOR"  # corners: the curve is the points' piecewise-linear TF
    mapping.update()
    _remember(obj)


def _is_linear(ramp, curve) -> tuple[bool, bool]:
    cr = ramp.color_ramp
    ramp_linear = cr.interpolation == "LINEAR" and cr.color_mode == "RGB"
    curve_linear = all(p.handle_type == "VECTOR" for p in curve.mapping.curves[0].points)
    return ramp_linear, curve_linear


def read_editor(obj):
    """(colour points, relative extinction points) the ramp and curve describe."""
    ramp, curve = nodes_of(obj)
    ramp_linear, curve_linear = _is_linear(ramp, curve)
    u = np.linspace(0.0, 1.0, SAMPLES)
    if ramp_linear:
        colors = [(e.position, tuple(e.color[:3])) for e in ramp.color_ramp.elements]
    else:
        colors = [(float(a), tuple(ramp.color_ramp.evaluate(float(a))[:3])) for a in u]
    mapping = curve.mapping
    mapping.initialize()
    if curve_linear:
        extinction = [tuple(p.location) for p in mapping.curves[0].points]
        extinction = [(min(max(x, 0.0), 1.0), min(max(y, 0.0), 1.0)) for x, y in extinction]
    else:
        extinction = [(float(a), min(max(mapping.evaluate(mapping.curves[0], float(a)), 0.0), 1.0)) for a in u]
    colors = [(p, tuple(max(c, 0.0) for c in rgb)) for p, rgb in sorted(colors)]
    return colors, sorted(extinction)


def reconcile(obj) -> str | None:
    """Bring the points and the widgets into step; which side moved ('editor', 'points')
    or None."""
    if not editable(obj) or nodes_of(obj) is None:
        return None
    settings = obj.volviz
    seen_editor, _, seen_points = settings.tf_editor_state.partition("\n")
    if editor_signature(obj) != seen_editor:
        colors, extinction = read_editor(obj)
        with volume_object.bulk_edit():
            volume_object.fill_points(settings, colors, extinction)
            volume_object.label_preset(settings)  # edited: Custom
        _remember(obj)
        refresh_derived(obj)
        return "editor"
    if points_signature(settings) != seen_points:
        write_editor(obj)
        return "points"
    return None


def after_edit(obj) -> None:
    """Once the points (or the range, the style, ...) changed: widgets and everything the
    TF drives follow."""
    if reconcile(obj) != "editor":
        refresh_derived(obj)


def reconcile_all() -> None:
    for obj in bpy.data.objects:
        if obj.type == "VOLUME" and obj.volviz.is_volume and obj.volviz.tf_editor is not None:
            reconcile(obj)


@bpy.app.handlers.persistent
def _on_depsgraph_update(scene, depsgraph) -> None:
    if not volume_object.in_bulk_edit():
        reconcile_all()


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
