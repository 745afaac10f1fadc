"""The Cycles/EEVEE material of a VolViz volume, derived from its transfer function.

    Attribute (the grid) [-> max(v, floor) -> log10, on a log scale]
      -> Map Range (TF normalisation to 0..1, clamped)
      -> ColorRamp "colour"      -> Principled Volume Color (or Emission Color)
      -> ColorRamp "extinction"  (alpha = sigma / sigma_max) x sigma_max -> Density

Both ramps interpolate linearly between the TF's own control points, so the
material is the TF exactly. A TF with more points than a ColorRamp holds
(32; feature bands merge into 256-entry tables) is sampled instead by an
Image Texture reading a packed float LUT image (RGB = colour, A =
sigma / sigma_max, channel-packed so alpha does not premultiply), of 4096
entries sampled nearest (``_lut_image``).

In Cycles the Principled Volume's Density is the extinction coefficient per
world unit; with Absorption Color black its extinction equals Density and
its albedo equals Color. Its default attribute multipliers ("density",
colour and temperature attributes) are cleared so the TF alone decides.

Styles:
  'scattering' : Color = TF colour (albedo), no emission.
  'emission'   : emission-absorption, as the preview: Color black (no
                 scattering), Emission Color = TF colour, Emission Strength = sigma,
                 so a homogeneous slab gives c (1 - exp(-sigma L)).

The clip box and the clip plane multiply extinction (and so the emission) by a mask
computed from the shading point's object coordinates (the plane's, from the plane
object's own space): Cycles and EEVEE cut where the preview cuts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core.label_maps import MAX_RENDER_LABELS, mask_grid_name
from ...core.transfer_function import LOG_FLOOR, TransferFunction

RAMP_MAX_ELEMENTS = 32  # Blender's ColorRamp limit
MATERIAL_STYLES = ("scattering", "emission")


def uses_ramps(tf: TransferFunction) -> bool:
    """True when both control-point lists fit a ColorRamp (else the LUT image path)."""
    return len(tf.color_points) <= RAMP_MAX_ELEMENTS and len(tf.extinction_points) <= RAMP_MAX_ELEMENTS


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


# Entries of the material's LUT image: sampled nearest (``_lut_image``), it is within half an
# entry (1/8190 of the TF's range) of the TF, and exact at both ends.
MATERIAL_LUT_SIZE = 4096


def _lut_image(name: str, tf: TransferFunction):
    """A packed, channel-packed float image holding the TF table (``TransferFunction.lut``:
    entry i the TF at u = i / (N - 1); RGB = colour, A = sigma / sigma_max), sampled nearest at
    the texel centre of u. Not filtered: EEVEE samples a Linear image texture in a volume
    shader from a coarser mipmap level, so it would not match Cycles (docs/benchmarks.md,
    "F12 with each engine", has by how much), where Closest is the same in both."""
    import bpy

    table = tf.lut(MATERIAL_LUT_SIZE).astype(np.float64)
    sigma_max = tf.max_extinction
    table[:, 3] = table[:, 3] / sigma_max if sigma_max > 0 else 0.0
    image = bpy.data.images.get(name)
    if image is None or tuple(image.size) != (MATERIAL_LUT_SIZE, 1):
        if image is not None:
            bpy.data.images.remove(image)
        image = bpy.data.images.new(name, MATERIAL_LUT_SIZE, 1, alpha=True, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    image.alpha_mode = "CHANNEL_PACKED"
    image.use_half_precision = False  # EEVEE's texture in float32, as the table
    image.pixels.foreach_set(table.astype(np.float32).ravel())
    image.pack()
    return image


def build_volume_material(
    name: str,
    grid_name: str,
    tf: TransferFunction,
    style: str = "scattering",
    anisotropy: float = 0.0,
    clip: Clip | None = None,
    inside_grid: str | None = None,
):
    """A new material (bpy.types.Material) for a volume of ``grid_name`` (``inside_grid``:
    see ``update_volume_material``)."""
    import bpy

    if style not in MATERIAL_STYLES:
        raise ValueError(f"style must be one of {MATERIAL_STYLES}")
    material = bpy.data.materials.new(name)
    if material.node_tree is None:  # Blender < 5 makes node trees on request only
        material.use_nodes = True
    update_volume_material(material, grid_name, tf, style, anisotropy, clip, inside_grid)
    return material


@dataclass(frozen=True)
class Clip:
    """What a material cuts away, as the preview does. The clip box: box fractions ``lo`` ..
    ``hi`` (each (x, y, z) in [0, 1]) of the box that ``box_to_object`` (4x4, row-major
    tuples) takes from [0, 1]^3 to object space (``texture_box_planes``); None for none.
    The clip planes: the objects named in ``plane_objects``, each keeping its local z >= 0.
    The bounds: the box (4x4 from [0, 1]^3, as ``box_to_object``) beyond which the preview
    draws nothing, where Cycles and EEVEE would draw something (the ring of face copies a
    VolViz VDB holds around its data, ``vdb_write._ringed_grid``; or a TF that gives the
    background 0 an extinction); None where nothing shows beyond it anyway."""

    box_to_object: tuple | None = None
    lo: tuple | None = None
    hi: tuple | None = None
    plane_objects: tuple = ()
    bounds: tuple | None = None


def _multiply(tree, a, b, location):
    if a is None:
        return b
    node = tree.nodes.new("ShaderNodeMath")
    node.operation = "MULTIPLY"
    node.location = location
    tree.links.new(a, node.inputs[0])
    tree.links.new(b, node.inputs[1])
    return node.outputs["Value"]


def _plane_mask(tree, plane_object, y: float = -1000):
    """1 where the shading point is on the +Z side of the plane object's local XY plane:
    Texture Coordinate's Object output in that object's space, so the cut follows the
    object live (moved, keyframed) with no rebuild."""
    import bpy

    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    coords.label = "clip plane"
    coords.object = bpy.data.objects.get(plane_object)
    coords.location = (-700, y)
    split = nodes.new("ShaderNodeSeparateXYZ")
    split.location = (-500, y)
    links.new(coords.outputs["Object"], split.inputs[0])
    side = nodes.new("ShaderNodeMath")
    side.operation = "GREATER_THAN"
    side.inputs[1].default_value = 0.0
    side.location = (-350, y)
    links.new(split.outputs["Z"], side.inputs[0])
    return side.outputs["Value"]


def clip_mask(tree, clip: Clip):
    """Nodes giving 1 where ``clip`` keeps the shading point and 0 where it cuts (the clip
    box, the bounds and the clip planes multiplied). Returns the mask socket."""
    mask = None
    if clip.box_to_object is not None:
        mask = _box_mask(tree, clip.box_to_object, clip.lo, clip.hi, "clip box", -400)
    if clip.bounds is not None:
        bounds = _box_mask(tree, clip.bounds, (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), "bounds", -1900)
        mask = _multiply(tree, mask, bounds, (150, -1900))
    for n, name in enumerate(clip.plane_objects):
        mask = _multiply(tree, mask, _plane_mask(tree, name, -1000 - 200 * n), (0, -1000 - 200 * n))
    return mask


def _box_mask(tree, box_to_object, lo, hi, label: str, y: float):
    """1 where the shading point's box fraction f_i = A_i . p + b_i (p: its object
    coordinates; A, b of the inverse of ``box_to_object``) lies within lo_i .. hi_i on every
    axis, else 0: the mask socket."""
    nodes, links = tree.nodes, tree.links
    mask = None
    to_box = np.linalg.inv(np.asarray(box_to_object, dtype=np.float64))
    coords = nodes.new("ShaderNodeTexCoord")
    coords.label = label
    coords.location = (-700, y - 100)
    for axis in range(3):
        row = y - 150 * axis
        dot = nodes.new("ShaderNodeVectorMath")
        dot.operation = "DOT_PRODUCT"
        dot.inputs[1].default_value = tuple(float(v) for v in to_box[axis, :3])
        dot.location = (-500, row)
        links.new(coords.outputs["Object"], dot.inputs[0])
        fraction = nodes.new("ShaderNodeMath")
        fraction.operation = "ADD"
        fraction.inputs[1].default_value = float(to_box[axis, 3])
        fraction.location = (-350, row)
        links.new(dot.outputs["Value"], fraction.inputs[0])
        for operation, bound in (("GREATER_THAN", lo[axis]), ("LESS_THAN", hi[axis])):
            test = nodes.new("ShaderNodeMath")
            test.operation = operation
            test.inputs[1].default_value = float(bound)
            test.location = (-200, row - (0 if operation == "GREATER_THAN" else 70))
            links.new(fraction.outputs["Value"], test.inputs[0])
            mask = _multiply(tree, mask, test.outputs["Value"], (0, row))
    return mask


def tf_node_chain(tree, value, tf: TransferFunction, lut_name: str):
    """Add the nodes that evaluate ``tf`` at the float socket ``value``.

    Returns (colour socket, extinction socket in 1/m). The same chain serves
    the volume material and the test that bakes it on a surface.
    """
    nodes, links = tree.nodes, tree.links
    if tf.log_scale:
        floor = nodes.new("ShaderNodeMath")
        floor.operation = "MAXIMUM"
        floor.inputs[1].default_value = LOG_FLOOR
        floor.location = (-500, 0)
        log = nodes.new("ShaderNodeMath")
        log.operation = "LOGARITHM"
        log.inputs[1].default_value = 10.0
        log.location = (-350, 0)
        links.new(value, floor.inputs[0])
        links.new(floor.outputs["Value"], log.inputs[0])
        value = log.outputs["Value"]
    offset, scale = tf.normalisation
    value_map = nodes.new("ShaderNodeMapRange")
    value_map.clamp = True
    value_map.inputs["From Min"].default_value = offset
    value_map.inputs["From Max"].default_value = offset + 1.0 / scale
    value_map.location = (-200, 0)
    links.new(value, value_map.inputs["Value"])
    scale_node = nodes.new("ShaderNodeMath")
    scale_node.operation = "MULTIPLY"
    scale_node.inputs[1].default_value = tf.max_extinction
    scale_node.location = (450, -200)

    if uses_ramps(tf):
        value_map.inputs["To Min"].default_value = 0.0
        value_map.inputs["To Max"].default_value = 1.0
        color_ramp = nodes.new("ShaderNodeValToRGB")
        color_ramp.label = "colour"
        color_ramp.location = (50, 200)
        ext_ramp = nodes.new("ShaderNodeValToRGB")
        ext_ramp.label = "extinction"
        ext_ramp.location = (50, -200)
        sigma_max = tf.max_extinction
        _fill_ramp(color_ramp, [u for u, _ in tf.color_points], [(*rgb, 1.0) for _, rgb in tf.color_points])
        _fill_ramp(
            ext_ramp,
            [u for u, _ in tf.extinction_points],
            [(1.0, 1.0, 1.0, s / sigma_max if sigma_max > 0 else 0.0) for _, s in tf.extinction_points],
        )
        links.new(value_map.outputs["Result"], color_ramp.inputs["Fac"])
        links.new(value_map.outputs["Result"], ext_ramp.inputs["Fac"])
        color_out, relative_ext = color_ramp.outputs["Color"], ext_ramp.outputs["Alpha"]
    else:
        # Texel centres: u = 0 at 0.5 / N, u = 1 at (N - 0.5) / N, as in the preview shader.
        value_map.inputs["To Min"].default_value = 0.5 / MATERIAL_LUT_SIZE
        value_map.inputs["To Max"].default_value = (MATERIAL_LUT_SIZE - 0.5) / MATERIAL_LUT_SIZE
        coords = nodes.new("ShaderNodeCombineXYZ")
        coords.inputs["Y"].default_value = 0.5
        coords.location = (50, 0)
        lut = nodes.new("ShaderNodeTexImage")
        lut.label = "transfer function"
        lut.image = _lut_image(lut_name, tf)
        lut.interpolation = "Closest"
        lut.extension = "EXTEND"
        lut.location = (200, 0)
        links.new(value_map.outputs["Result"], coords.inputs["X"])
        links.new(coords.outputs["Vector"], lut.inputs["Vector"])
        color_out, relative_ext = lut.outputs["Color"], lut.outputs["Alpha"]
    links.new(relative_ext, scale_node.inputs[0])
    return color_out, scale_node.outputs["Value"]


def update_volume_material(
    material,
    grid_name: str,
    tf: TransferFunction,
    style: str = "scattering",
    anisotropy: float = 0.0,
    clip: Clip | None = None,
    inside_grid: str | None = None,
) -> None:
    """Rebuild the node tree from the TF (called whenever the TF changes).

    anisotropy : Henyey-Greenstein g of the scattering (Mitsuba's ``hg`` phase).
    clip : the clip box and plane, a mask on the extinction and so the emission (None: nothing cut).
    inside_grid : the grid of where the field is defined (an FE mesh with holes), or None: the
        field is then interpolated within it, as the preview does (``_within_inside``).
    """
    tree, volume = _fresh_volume_shader(material, anisotropy)
    nodes, links = tree.nodes, tree.links
    attribute = nodes.new("ShaderNodeAttribute")
    attribute.attribute_name = grid_name
    attribute.location = (-700, 0)
    value, inside = attribute.outputs["Fac"], None
    if inside_grid is not None:
        value, inside = _within_inside(tree, value, inside_grid)
    color_out, sigma_out = tf_node_chain(tree, value, tf, f"{material.name} LUT")
    if inside is not None:
        sigma_out = _multiply(tree, sigma_out, inside, (600, -450))
    if clip is not None:
        sigma_out = _multiply(tree, sigma_out, clip_mask(tree, clip), (600, -300))  # the clipped extinction
    links.new(sigma_out, volume.inputs["Density"])
    if style == "scattering":
        links.new(color_out, volume.inputs["Color"])
        volume.inputs["Emission Strength"].default_value = 0.0
    else:
        volume.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        links.new(color_out, volume.inputs["Emission Color"])
        links.new(sigma_out, volume.inputs["Emission Strength"])


def _within_inside(tree, value, inside_grid: str):
    """(value, inside) sockets of a field defined within the mask ``inside_grid`` (1 inside,
    0 in its holes): the field interpolated among the inside voxels, value / mask (Cycles
    interpolates both alike, and the field is 0 outside), and 1 where the interpolated mask
    reaches 1/2, else 0 (the faces between inside and outside voxels): the preview's HOLES."""
    nodes, links = tree.nodes, tree.links
    mask = nodes.new("ShaderNodeAttribute")
    mask.attribute_name = inside_grid
    mask.location = (-900, -250)
    floor = nodes.new("ShaderNodeMath")
    floor.operation = "MAXIMUM"
    floor.inputs[1].default_value = 1e-6
    floor.location = (-700, -250)
    links.new(mask.outputs["Fac"], floor.inputs[0])
    divide = nodes.new("ShaderNodeMath")
    divide.operation = "DIVIDE"
    divide.location = (-550, -100)
    links.new(value, divide.inputs[0])
    links.new(floor.outputs["Value"], divide.inputs[1])
    step = nodes.new("ShaderNodeMath")
    step.operation = "GREATER_THAN"
    step.inputs[1].default_value = 0.5 - 1e-6
    step.location = (-550, -350)
    links.new(mask.outputs["Fac"], step.inputs[0])
    return divide.outputs["Value"], step.outputs["Value"]


def _fresh_volume_shader(material, anisotropy: float):
    """(tree, Principled Volume) of ``material`` emptied and rebuilt: the volume shader into
    the output, no absorption colour, the phase's anisotropy, none of its own attributes
    (every input is linked or set by the caller)."""
    tree = material.node_tree
    tree.nodes.clear()
    output = tree.nodes.new("ShaderNodeOutputMaterial")
    output.location = (1000, 0)
    volume = tree.nodes.new("ShaderNodeVolumePrincipled")
    volume.location = (750, 0)
    volume.inputs["Absorption Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    volume.inputs["Anisotropy"].default_value = anisotropy
    for attribute_socket in ("Density Attribute", "Color Attribute", "Temperature Attribute"):
        volume.inputs[attribute_socket].default_value = ""
    tree.links.new(volume.outputs["Volume"], output.inputs["Volume"])
    return tree, volume


def _label_sums(tree, grid_name: str, table):
    """(sum of colour x mask, sum of masks) sockets over the table's visible labels, each
    label's mask grid read by an Attribute node (at most MAX_RENDER_LABELS labels)."""
    nodes, links = tree.nodes, tree.links
    color_sum = mask_sum = None
    shown = [(k, rgb) for k, rgb, visible in table.labels[:MAX_RENDER_LABELS] if visible]
    for n, (label, rgb) in enumerate(shown):
        attribute = nodes.new("ShaderNodeAttribute")
        attribute.attribute_name = mask_grid_name(grid_name, label)
        attribute.label = f"label {label}"
        attribute.location = (-900, -120 * n)
        tinted = nodes.new("ShaderNodeVectorMath")
        tinted.operation = "SCALE"
        tinted.inputs[0].default_value = tuple(rgb)
        tinted.location = (-700, -120 * n)
        links.new(attribute.outputs["Fac"], tinted.inputs["Scale"])
        if color_sum is None:
            color_sum, mask_sum = tinted.outputs["Vector"], attribute.outputs["Fac"]
            continue
        add_color = nodes.new("ShaderNodeVectorMath")
        add_color.operation = "ADD"
        add_color.location = (-500, -120 * n)
        links.new(color_sum, add_color.inputs[0])
        links.new(tinted.outputs["Vector"], add_color.inputs[1])
        add_mask = nodes.new("ShaderNodeMath")
        add_mask.operation = "ADD"
        add_mask.location = (-500, -120 * n - 60)
        links.new(mask_sum, add_mask.inputs[0])
        links.new(attribute.outputs["Fac"], add_mask.inputs[1])
        color_sum, mask_sum = add_color.outputs["Vector"], add_mask.outputs["Value"]
    return color_sum, mask_sum


def update_label_material(
    material, grid_name: str, table, style: str = "emission", anisotropy: float = 0.0, clip: Clip | None = None
) -> None:
    """The material of a label map: one mask grid per label (``label_maps.mask_grid_name``,
    written with the IDs), so no ID is ever interpolated into another. Extinction is the
    table's per visible label (sum of masks x extinction); emission style: emitted colour
    sum of colour x mask at that rate; scattering: the masks' mean colour as albedo."""
    tree, volume = _fresh_volume_shader(material, anisotropy)
    nodes, links = tree.nodes, tree.links
    color_sum, mask_sum = _label_sums(tree, grid_name, table)
    if color_sum is None:  # nothing shown
        volume.inputs["Density"].default_value = 0.0
        volume.inputs["Emission Strength"].default_value = 0.0
        return
    extinction = nodes.new("ShaderNodeMath")
    extinction.operation = "MULTIPLY"
    extinction.inputs[1].default_value = table.extinction
    extinction.location = (300, -200)
    links.new(mask_sum, extinction.inputs[0])
    strength_socket = None
    sigma = extinction.outputs["Value"]
    if clip is not None:
        mask = clip_mask(tree, clip)
        sigma = _multiply(tree, sigma, mask, (450, -300))
        strength_socket = mask
    links.new(sigma, volume.inputs["Density"])
    if style == "emission":
        volume.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        links.new(color_sum, volume.inputs["Emission Color"])
        if strength_socket is None:
            volume.inputs["Emission Strength"].default_value = table.extinction
        else:
            strength = nodes.new("ShaderNodeMath")
            strength.operation = "MULTIPLY"
            strength.inputs[1].default_value = table.extinction
            strength.location = (450, -450)
            links.new(strength_socket, strength.inputs[0])
            links.new(strength.outputs["Value"], volume.inputs["Emission Strength"])
        return
    floor = nodes.new("ShaderNodeMath")
    floor.operation = "MAXIMUM"
    floor.inputs[1].default_value = 1e-6
    floor.location = (300, 100)
    links.new(mask_sum, floor.inputs[0])
    inverse = nodes.new("ShaderNodeMath")
    inverse.operation = "DIVIDE"
    inverse.inputs[0].default_value = 1.0
    inverse.location = (450, 100)
    links.new(floor.outputs["Value"], inverse.inputs[1])
    mean = nodes.new("ShaderNodeVectorMath")
    mean.operation = "SCALE"
    mean.location = (600, 150)
    links.new(color_sum, mean.inputs[0])
    links.new(inverse.outputs["Value"], mean.inputs["Scale"])
    links.new(mean.outputs["Vector"], volume.inputs["Color"])
    volume.inputs["Emission Strength"].default_value = 0.0
