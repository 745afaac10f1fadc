"""The Cycles/EEVEE material of a VolViz volume, derived from its transfer function.

attribute (the grid) -> Map Range (value range to 0..1, clamped)
  -> ColorRamp "colour"     -> Principled Volume Color / Emission Color
  -> ColorRamp "extinction" (alpha = sigma / sigma_max) x sigma_max -> Density
Both ramps interpolate linearly, like the TF itself. In Cycles the Principled
Volume's density is the extinction coefficient per world unit; with Absorption
Color black its extinction equals Density and its albedo equals Color.

Styles:
  'scattering' : Color = TF colour (albedo), no emission.
  'emission'   : emission-absorption, as the preview: Color black (no
                 scattering), Emission Color = TF colour, Emission Strength = sigma,
                 so a homogeneous slab gives c (1 - exp(-sigma L)).
"""

from __future__ import annotations

import numpy as np

from ..addon.transfer_function import TransferFunction

RAMP_MAX_ELEMENTS = 32  # Blender's ColorRamp limit
MATERIAL_STYLES = ("scattering", "emission")


def _fill_ramp(ramp_node, positions, rgba) -> None:
    elements = ramp_node.color_ramp.elements
    ramp_node.color_ramp.interpolation = "LINEAR"
    while len(elements) > 1:
        elements.remove(elements[-1])
    elements[0].position = float(positions[0])
    elements[0].color = tuple(float(c) for c in rgba[0])
    for pos, col in zip(positions[1:], rgba[1:], strict=True):
        element = elements.new(float(pos))
        element.color = tuple(float(c) for c in col)


def _tf_tables(tf: TransferFunction):
    """Colour and extinction stops (positions, RGBA) within the ramp limit."""
    if len(tf.color_points) <= RAMP_MAX_ELEMENTS:
        cpos = np.array([u for u, _ in tf.color_points])
    else:
        cpos = np.linspace(0, 1, RAMP_MAX_ELEMENTS)
    if len(tf.extinction_points) <= RAMP_MAX_ELEMENTS:
        epos = np.array([u for u, _ in tf.extinction_points])
    else:
        epos = np.linspace(0, 1, RAMP_MAX_ELEMENTS)
    colors = np.c_[tf.color_at(cpos), np.ones(len(cpos))]
    sigma_max = tf.max_extinction
    alpha = tf.extinction_at(epos) / sigma_max if sigma_max > 0 else np.zeros(len(epos))
    ext = np.c_[np.ones((len(epos), 3)), alpha]
    return cpos, colors, epos, ext, sigma_max


def build_volume_material(name: str, grid_name: str, tf: TransferFunction, style: str = "scattering"):
    """A new material (bpy.types.Material) for a volume of ``grid_name``."""
    import bpy

    if style not in MATERIAL_STYLES:
        raise ValueError(f"style must be one of {MATERIAL_STYLES}")
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # Blender < 5 makes node trees on request only
        material.use_nodes = True
    update_volume_material(material, grid_name, tf, style)
    return material


def update_volume_material(material, grid_name: str, tf: TransferFunction, style: str = "scattering") -> None:
    """Rebuild the node tree from the TF (called whenever the TF changes)."""
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    nodes.clear()
    output = nodes.new("ShaderNodeOutputMaterial")
    output.location = (900, 0)
    volume = nodes.new("ShaderNodeVolumePrincipled")
    volume.location = (650, 0)
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = grid_name
    attribute.location = (-400, 0)
    value_map = nodes.new("ShaderNodeMapRange")
    value_map.clamp = True
    value_map.inputs["From Min"].default_value = tf.value_range[0]
    value_map.inputs["From Max"].default_value = tf.value_range[1]
    value_map.inputs["To Min"].default_value = 0.0
    value_map.inputs["To Max"].default_value = 1.0
    value_map.location = (-200, 0)
    color_ramp = nodes.new("ShaderNodeValToRGB")
    color_ramp.label = "colour"
    color_ramp.location = (50, 200)
    ext_ramp = nodes.new("ShaderNodeValToRGB")
    ext_ramp.label = "extinction"
    ext_ramp.location = (50, -200)
    scale = nodes.new("ShaderNodeMath")
    scale.operation = "MULTIPLY"
    scale.location = (350, -200)

    cpos, colors, epos, ext, sigma_max = _tf_tables(tf)
    _fill_ramp(color_ramp, cpos, colors)
    _fill_ramp(ext_ramp, epos, ext)
    scale.inputs[1].default_value = sigma_max

    links.new(attribute.outputs["Fac"], value_map.inputs["Value"])
    links.new(value_map.outputs["Result"], color_ramp.inputs["Fac"])
    links.new(value_map.outputs["Result"], ext_ramp.inputs["Fac"])
    links.new(ext_ramp.outputs["Alpha"], scale.inputs[0])
    links.new(scale.outputs["Value"], volume.inputs["Density"])
    volume.inputs["Absorption Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    # The Principled Volume multiplies Density by a "density" attribute and
    # reads colour and temperature attributes by default: the TF alone decides.
    for attribute_socket in ("Density Attribute", "Color Attribute", "Temperature Attribute"):
        volume.inputs[attribute_socket].default_value = ""
    if style == "scattering":
        links.new(color_ramp.outputs["Color"], volume.inputs["Color"])
        volume.inputs["Emission Strength"].default_value = 0.0
    else:
        volume.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        links.new(color_ramp.outputs["Color"], volume.inputs["Emission Color"])
        links.new(scale.outputs["Value"], volume.inputs["Emission Strength"])
    links.new(volume.outputs["Volume"], output.inputs["Volume"])
