"""The preview's isosurface as a mesh, for Cycles and EEVEE.

A mesh object with Blender's own Volume to Mesh modifier reading the VolViz volume's
grid at the object's Threshold: the same surface the preview's iso mode finds (its
first hit above the threshold), made by Blender (OpenVDB's volume-to-mesh) at the
grid's resolution. The mesh is parented to the volume, so it follows it; its material
is a Principled BSDF in the transfer function's colour at the threshold, the colour the
preview shades. A Threshold or transfer-function edit updates the modifier and the
colour (``sync``).
"""

from __future__ import annotations

import bpy

from ..core.errors import VolVizError
from .volume_object import transfer_function_of

MODIFIER_NAME = "VolViz Isosurface"
SOURCE_KEY = "volviz_isosurface_of"  # on the mesh object: the volume object's name


def isosurfaces_of(obj) -> list:
    """The isosurface mesh objects made from the volume object ``obj``."""
    found = []
    for candidate in bpy.data.objects:
        modifier = candidate.modifiers.get(MODIFIER_NAME) if candidate.type == "MESH" else None
        if modifier is not None and modifier.object == obj:
            found.append(candidate)
    return found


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
    material.diffuse_color = color
    bsdf = material.node_tree.nodes.get("Principled BSDF")
    if bsdf is not None:
        bsdf.inputs["Base Color"].default_value = color
        bsdf.inputs["Roughness"].default_value = 0.5
    return material


def make_isosurface(volume_obj, hide_volume: bool = True):
    """The isosurface mesh object of ``volume_obj`` (made, or the existing one updated);
    all or nothing. hide_volume : hide the volume itself in renders, as the preview's iso
    mode shows only the surface."""
    existing = isosurfaces_of(volume_obj)
    if existing:
        sync(volume_obj)
        mesh_obj = existing[0]
    else:
        settings = volume_obj.volviz
        name = f"{volume_obj.name} Isosurface"
        made = []
        try:
            mesh = bpy.data.meshes.new(name)
            made.append((bpy.data.meshes, mesh))
            material = _material(name, surface_color(settings))
            made.append((bpy.data.materials, material))
            mesh.materials.append(material)
            mesh_obj = bpy.data.objects.new(name, mesh)
            made.append((bpy.data.objects, mesh_obj))
            modifier = mesh_obj.modifiers.new(MODIFIER_NAME, "VOLUME_TO_MESH")
            modifier.object = volume_obj
            modifier.grid_name = settings.field_name
            modifier.threshold = settings.iso_value
            modifier.resolution_mode = "GRID"
            modifier.adaptivity = 0.0
            modifier.use_smooth_shade = True
            mesh_obj.parent = volume_obj
            mesh_obj[SOURCE_KEY] = volume_obj.name
            for collection in volume_obj.users_collection:
                collection.objects.link(mesh_obj)
        except (RuntimeError, TypeError, VolVizError) as err:
            for store, block in reversed(made):
                store.remove(block)
            raise VolVizError(f"cannot make the isosurface mesh ({err})", element=volume_obj.name) from None
    if hide_volume:
        volume_obj.hide_render = True
    return mesh_obj


def sync(volume_obj) -> None:
    """Bring the volume's isosurface meshes to its Threshold, grid and TF colour."""
    meshes = isosurfaces_of(volume_obj)
    if not meshes:
        return
    settings = volume_obj.volviz
    try:
        color = surface_color(settings)
    except VolVizError:
        return  # an invalid TF while typing: keep the last colour
    for mesh_obj in meshes:
        modifier = mesh_obj.modifiers[MODIFIER_NAME]
        if modifier.threshold != settings.iso_value:
            modifier.threshold = settings.iso_value
        if modifier.grid_name != settings.field_name:
            modifier.grid_name = settings.field_name
        material = mesh_obj.data.materials[0] if mesh_obj.data.materials else None
        bsdf = material.node_tree.nodes.get("Principled BSDF") if material is not None else None
        if bsdf is not None and tuple(bsdf.inputs["Base Color"].default_value) != color:
            bsdf.inputs["Base Color"].default_value = color
            material.diffuse_color = color
