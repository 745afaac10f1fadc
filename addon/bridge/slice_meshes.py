"""The preview's slices as planes that Cycles and EEVEE render.

Each slice of the object's slice settings becomes a quad mesh, parented to the volume,
spanning the volume's box at its fraction along its axis. Its material reads the field on
the slice from a float image (the trilinear field at the grid's own samples on that plane,
``core.slice_settings.slice_value_image``; the image interpolates bilinearly between them,
so the material sees the preview's trilinear value) and applies the transfer function's
colour to it with the same node chain as the volume material (post-classification, as
the preview's slice shader), emitted at strength 1 with the slice opacity (Transparent
mixed in). The volume's current frame is baked; edits to the slice settings or the TF
rebuild the planes (``sync``).
"""

from __future__ import annotations

import bpy
import numpy as np

from ...core.errors import VolVizError
from ...core.slice_settings import box_polygon, plane_basis, slice_value_image, texture_plane, trilinear_at
from .cycles_material import tf_node_chain
from .object_settings import slice_settings_of
from .sequence_frames import volume_file_at
from .tf_settings import transfer_function_of
from .vdb_read import read_vdb
from .volume_object import remove_objects

SOURCE_KEY = "volviz_slice_of"  # on each slice object: the volume object's name


def slices_of(obj) -> list:
    """The slice plane objects made from the volume object ``obj``."""
    return [o for o in bpy.data.objects if o.get(SOURCE_KEY) == obj.name and o.parent == obj]


def _value_image(name: str, values: np.ndarray):
    """A packed float image of a (n_u, n_v) value array: pixel (u, v) = values[u, v]."""
    n_u, n_v = values.shape
    image = bpy.data.images.new(name, n_u, n_v, alpha=False, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    rgba = np.ones((n_v, n_u, 4), np.float32)
    rgba[..., :3] = values.T[..., None]  # Blender images are rows of u, bottom row first
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def _slice_material(name: str, image, tf, opacity: float):
    material = bpy.data.materials.new(name)
    if material.node_tree is None:
        material.use_nodes = True
    tree = material.node_tree
    nodes, links = tree.nodes, tree.links
    nodes.clear()
    texture = nodes.new("ShaderNodeTexImage")
    texture.image = image
    texture.interpolation = "Linear"
    texture.extension = "EXTEND"
    texture.location = (-900, 0)
    color, _sigma = tf_node_chain(tree, texture.outputs["Color"], tf, f"{name} LUT")
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Strength"].default_value = 1.0
    emission.location = (500, 100)
    links.new(color, emission.inputs["Color"])
    transparent = nodes.new("ShaderNodeBsdfTransparent")
    transparent.location = (500, -100)
    mix = nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = opacity
    mix.location = (700, 0)
    links.new(transparent.outputs["BSDF"], mix.inputs[1])
    links.new(emission.outputs["Emission"], mix.inputs[2])
    output = nodes.new("ShaderNodeOutputMaterial")
    output.location = (900, 0)
    links.new(mix.outputs["Shader"], output.inputs["Surface"])
    return material


def _quad(name: str, box_to_object: np.ndarray, axis: int, fraction: float):
    """A quad mesh spanning the box at ``fraction`` along ``axis``, UVs 0..1 along the
    other two axes (u the lower, v the higher)."""
    u, v = [a for a in range(3) if a != axis]
    corners, uvs = [], []
    for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
        q = np.zeros(3)
        q[axis], q[u], q[v] = fraction, a, b
        corners.append(tuple(box_to_object[:3, :3] @ q + box_to_object[:3, 3]))
        uvs.append((a, b))
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(corners, [], [(0, 1, 2, 3)])
    layer = mesh.uv_layers.new(name="UVMap")
    for loop, uv in zip(mesh.loops, uvs, strict=True):
        layer.data[loop.index].uv = uv
    return mesh


OBLIQUE_SAMPLES_PER_VOXEL = 2  # the value image's pixels per voxel across an oblique slice


def _oblique(name: str, box_to_object: np.ndarray, plane_tex, data: np.ndarray):
    """(mesh, values) of an oblique slice: the polygon where the texture-space plane cuts the
    box, UVs spanning its bounding rectangle in the plane, and the trilinear field sampled
    at that rectangle's pixel centres (``OBLIQUE_SAMPLES_PER_VOXEL`` per voxel), or None
    when the plane misses the box."""
    polygon = box_polygon(plane_tex)
    if not len(polygon):
        return None
    u, v = plane_basis(np.asarray(plane_tex)[:3])
    centre = polygon.mean(axis=0)
    a, b = (polygon - centre) @ u, (polygon - centre) @ v
    lo, size = np.array([a.min(), b.min()]), np.maximum(np.array([np.ptp(a), np.ptp(b)]), 1e-9)
    n_u, n_v = (max(2, int(np.ceil(OBLIQUE_SAMPLES_PER_VOXEL * s * max(data.shape)))) for s in size)
    su = lo[0] + (np.arange(n_u) + 0.5) / n_u * size[0]
    sv = lo[1] + (np.arange(n_v) + 0.5) / n_v * size[1]
    points = centre + su[:, None, None] * u + sv[None, :, None] * v
    values = trilinear_at(data, points.reshape(-1, 3)).reshape(n_u, n_v)
    corners = polygon @ box_to_object[:3, :3].T + box_to_object[:3, 3]
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(c) for c in corners], [], [tuple(range(len(corners)))])
    layer = mesh.uv_layers.new(name="UVMap")
    for loop in mesh.loops:
        k = loop.vertex_index
        layer.data[loop.index].uv = ((a[k] - lo[0]) / size[0], (b[k] - lo[1]) / size[1])
    return mesh, values


def _slice_object(volume_obj, name: str, mesh, made: list) -> None:
    """A slice object of ``mesh`` (in the volume's object space), parented to the volume,
    added to ``made`` before it is linked (so a failure removes it too)."""
    slice_obj = bpy.data.objects.new(name, mesh)
    made.append(slice_obj)
    slice_obj[SOURCE_KEY] = volume_obj.name
    slice_obj.parent = volume_obj
    for collection in volume_obj.users_collection:
        collection.objects.link(slice_obj)


def _remove(objects) -> None:
    """Remove slice objects with their meshes and materials (``remove_objects``) and the
    value images no one else uses."""
    images = [
        node.image
        for obj in objects
        for material in obj.data.materials
        if material is not None
        for node in material.node_tree.nodes
        if node.type == "TEX_IMAGE" and node.image
    ]
    remove_objects(objects)
    for image in images:
        if image.users == 0:
            bpy.data.images.remove(image)


def make_slices(volume_obj) -> list:
    """The slice planes of ``volume_obj``'s slice settings (the old ones replaced); all or
    nothing. Raises VolVizError when the object shows no slices or its file cannot be read."""
    if volume_obj.volviz.is_labels:
        raise VolVizError("slice planes of label maps are not made yet", element=volume_obj.name)
    settings = slice_settings_of(volume_obj)
    if settings is None or not settings.count:
        raise VolVizError(
            "the volume shows no slices (choose Orthogonal, Multi-Slice or Along a Plane)", element=volume_obj.name
        )
    path = volume_file_at(volume_obj)
    if path is None:
        raise VolVizError("the volume sequence shows nothing at this frame", element=volume_obj.name)
    volume = read_vdb(path, volume_obj.volviz.field_name or None)[0]
    tf = transfer_function_of(volume_obj.volviz)
    box = volume.unit_box_to_world()  # object space: the VDB's transform
    made_objects = []
    try:
        for k, (axis, fraction) in enumerate(settings.planes):
            name = f"{volume_obj.name} Slice {'XYZ'[axis]} {k}"
            values = slice_value_image(fraction, volume.data, axis)
            mesh = _quad(name, box, axis, fraction)
            material = _slice_material(name, _value_image(name, values), tf, settings.opacity)
            mesh.materials.append(material)
            _slice_object(volume_obj, name, mesh, made_objects)
        to_object = np.array(volume_obj.matrix_world, dtype=np.float64)
        for k, plane in enumerate(settings.oblique):
            name = f"{volume_obj.name} Slice Plane {k}"
            made = _oblique(name, box, texture_plane(texture_plane(plane, to_object), box), volume.data)
            if made is None:
                continue  # the plane misses the volume
            mesh, values = made
            mesh.materials.append(_slice_material(name, _value_image(name, values), tf, settings.opacity))
            _slice_object(volume_obj, name, mesh, made_objects)
    except BaseException:
        _remove(made_objects)
        raise
    _remove([o for o in slices_of(volume_obj) if o not in made_objects])
    return made_objects


def sync(volume_obj) -> None:
    """Rebuild the volume's slice planes after an edit, when it has any (none left when the
    object no longer shows slices)."""
    existing = slices_of(volume_obj)
    if not existing:
        return
    if slice_settings_of(volume_obj) is None:
        _remove(existing)
        return
    try:
        make_slices(volume_obj)
    except VolVizError as err:
        print(f"VolViz slices: {err}")
