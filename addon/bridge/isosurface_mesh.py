"""The preview's isosurfaces as meshes, for Cycles and EEVEE.

A mesh object per surface, each with Blender's own Volume to Mesh modifier reading the
VolViz volume's grid at the surface's threshold: the Threshold's surface and every shown
one of More Isosurfaces, the same surfaces the preview's iso mode finds, made by Blender
(OpenVDB's volume-to-mesh) at the grid's resolution. Each mesh is parented to the volume,
so it follows it; its material is a Principled BSDF in the surface's colour (the transfer
function's at the Threshold), with the surface's opacity as its Alpha. A Threshold,
surface or transfer-function edit updates the meshes, and adds or removes them as surfaces
are added or removed once meshes exist (``sync``).
"""

from __future__ import annotations

import bpy

from ...core.errors import VolVizError
from .object_settings import MAX_MORE_ISOSURFACES
from .tf_settings import transfer_function_of

MODIFIER_NAME = "VolViz Isosurface"
SOURCE_KEY = "volviz_isosurface_of"  # on the mesh object: the volume object's name
INDEX_KEY = "volviz_isosurface_index"  # on the mesh object: which surface (0: the Threshold's)


def isosurfaces_of(obj) -> list:
    """The isosurface mesh objects made from the volume object ``obj``, in surface order."""
    found = []
    for candidate in bpy.data.objects:
        modifier = candidate.modifiers.get(MODIFIER_NAME) if candidate.type == "MESH" else None
        if modifier is not None and modifier.object == obj:
            found.append(candidate)
    return sorted(found, key=lambda o: o.get(INDEX_KEY, 0))


def surface_specs(volume_obj) -> list:
    """(threshold, RGBA with the opacity as alpha) of each surface the meshes show: the
    Threshold's in the TF's colour at its Opacity, then every shown one of More Isosurfaces."""
    settings = volume_obj.volviz
    specs = [(settings.iso_value, (*surface_color(settings)[:3], settings.iso_opacity))]
    more = [item for item in settings.more_isosurfaces if item.enabled][:MAX_MORE_ISOSURFACES]
    return specs + [(item.value, (*item.color, item.opacity)) for item in more]


def surface_color(settings) -> tuple:
    """The transfer function's colour at the threshold (RGBA), as the preview's iso mode shades it."""
    import numpy as np

    tf = transfer_function_of(settings)
    color, _sigma = tf.classify(np.array([settings.iso_value], dtype=np.float64))
    return (*(float(c) for c in color[0]), 1.0)


def _material(name: str, color: tuple):
    material = bpy.data.materials.new(name)
    if material.node_tree is None:
        material.use_nodes = True
    bsdf = material.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Roughness"].default_value = 0.5
    _paint(material, color)
    return material


def _paint(material, rgba: tuple) -> None:
    """The surface's colour (RGB) and opacity (A, the BSDF's Alpha)."""
    bsdf = material.node_tree.nodes.get("Principled BSDF") if material is not None else None
    if bsdf is None:
        return
    color = (*rgba[:3], 1.0)
    if tuple(bsdf.inputs["Base Color"].default_value) != color:
        bsdf.inputs["Base Color"].default_value = color
        material.diffuse_color = color
    if bsdf.inputs["Alpha"].default_value != rgba[3]:
        bsdf.inputs["Alpha"].default_value = rgba[3]


def _new_surface_mesh(volume_obj, index: int, threshold: float, rgba: tuple, made: list):
    """One surface's mesh object (its mesh, material and modifier), recorded in ``made``."""
    suffix = "" if index == 0 else f" {index + 1}"
    name = f"{volume_obj.name} Isosurface{suffix}"
    mesh = bpy.data.meshes.new(name)
    made.append((bpy.data.meshes, mesh))
    material = _material(name, rgba)
    made.append((bpy.data.materials, material))
    mesh.materials.append(material)
    mesh_obj = bpy.data.objects.new(name, mesh)
    made.append((bpy.data.objects, mesh_obj))
    modifier = mesh_obj.modifiers.new(MODIFIER_NAME, "VOLUME_TO_MESH")
    modifier.object = volume_obj
    modifier.grid_name = volume_obj.volviz.field_name
    modifier.threshold = threshold
    modifier.resolution_mode = "GRID"
    modifier.adaptivity = 0.0
    modifier.use_smooth_shade = True
    mesh_obj.parent = volume_obj
    mesh_obj[SOURCE_KEY] = volume_obj.name
    mesh_obj[INDEX_KEY] = index
    for collection in volume_obj.users_collection:
        collection.objects.link(mesh_obj)
    return mesh_obj


def make_isosurface(volume_obj, hide_volume: bool = True):
    """The isosurface meshes of ``volume_obj``, one per surface (made, or the existing ones
    updated); all or nothing. Returns the Threshold's mesh object. hide_volume : hide the
    volume itself in renders, as the preview's iso mode shows only the surfaces."""
    made = []
    try:
        meshes = _reconcile(volume_obj, made)
    except (RuntimeError, TypeError, VolVizError) as err:
        for store, block in reversed(made):
            store.remove(block)
        raise VolVizError(f"cannot make the isosurface mesh ({err})", element=volume_obj.name) from None
    if hide_volume:
        volume_obj.hide_render = True
    return meshes[0]


def _reconcile(volume_obj, made: list) -> list:
    """One mesh per surface spec: existing ones updated, missing ones made, extra ones removed."""
    specs = surface_specs(volume_obj)
    by_index = {o.get(INDEX_KEY, 0): o for o in isosurfaces_of(volume_obj)}
    meshes = []
    for index, (threshold, rgba) in enumerate(specs):
        mesh_obj = by_index.pop(index, None)
        if mesh_obj is None:
            mesh_obj = _new_surface_mesh(volume_obj, index, threshold, rgba, made)
        modifier = mesh_obj.modifiers[MODIFIER_NAME]
        if modifier.threshold != threshold:
            modifier.threshold = threshold
        if modifier.grid_name != volume_obj.volviz.field_name:
            modifier.grid_name = volume_obj.volviz.field_name
        _paint(mesh_obj.data.materials[0] if mesh_obj.data.materials else None, rgba)
        meshes.append(mesh_obj)
    for extra in by_index.values():  # surfaces removed or hidden since
        mesh, materials = extra.data, list(extra.data.materials)
        bpy.data.objects.remove(extra)
        if mesh.users == 0:
            bpy.data.meshes.remove(mesh)
        for material in materials:
            if material is not None and material.users == 0:
                bpy.data.materials.remove(material)
    return meshes


def sync(volume_obj) -> None:
    """Bring the volume's isosurface meshes, once made, to its surfaces, grid and TF colour."""
    if not isosurfaces_of(volume_obj):
        return
    try:
        _reconcile(volume_obj, [])
    except VolVizError:
        return  # an invalid TF while typing: keep the last colours
