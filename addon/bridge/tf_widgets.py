"""The transfer function's widgets as data: a hidden node group per VolViz volume
(``.VolViz TF <object>``) holding one ColorRamp node (the colour) and one Float Curve node
(the relative extinction), written from the object's points and read back, with the
state signatures that tell which side changed. ``addon.ui.tf_editor`` keeps the two in step
and draws them; this module needs nothing else of the add-on, so ``volume_object`` can
make an editor with every new volume.

A linear RGB ramp's stops and a curve of vector (corner) points are the points exactly;
any other interpolation (ease, B-spline, constant, HSV, smooth handles) is sampled at 256
positions. A ramp holds at most 32 stops: a colour map's 256 entries are shown as the 32
that reproduce it best (``core.color_ramp_fit``).
"""

from __future__ import annotations

import hashlib

import bpy
import numpy as np

from ...core.color_ramp_fit import MAX_RAMP_STOPS, fit_stops

PREFIX = ".VolViz TF "  # a leading dot keeps the group out of the Add menus' lists
SAMPLES = 256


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


def _digest(parts) -> str:
    """A short fingerprint of a state (the object keeps two of these, not the states)."""
    return hashlib.sha1("|".join(parts).encode()).hexdigest()


def editor_signature(obj) -> str:
    ramp, curve = nodes_of(obj)
    cr = ramp.color_ramp
    parts = [cr.interpolation, cr.color_mode, cr.hue_interpolation]
    parts += [_rounded((e.position, *e.color[:3])) for e in cr.elements]
    mapping = curve.mapping
    parts += [mapping.extend] + [f"{p.handle_type}:{_rounded(p.location)}" for p in mapping.curves[0].points]
    return _digest(parts)


def points_signature(settings) -> str:
    colors = [_rounded((p.position, *p.color)) for p in settings.color_points]
    extinction = [_rounded((p.position, p.extinction)) for p in settings.extinction_points]
    return _digest([*colors, "#", *extinction])


def remember(obj) -> None:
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
    remember(obj)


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
