"""Blender Volume objects backed by VolViz VDB files: made all or nothing, removed with
their data, their box in the world, a TF file applied to one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.label_maps import LabelTable, palette_color
from ...core.transfer_function import TransferFunction
from . import tf_widgets
from .cycles_material import build_volume_material, update_label_material
from .object_material import refresh_material
from .sequence_frames import volume_file_at
from .tf_settings import apply_transfer_function, bulk_edit
from .vdb_read import inside_grid_of


def create_volume_object(
    collection,
    vdb_path,
    grid_name: str,
    tf: TransferFunction,
    name: str,
    preset: str = "custom",
    style: str = defaults.STYLE,
    anisotropy: float = 0.0,
    statistics=None,
    source=None,
    label_ids=None,
    units: str = "",
    magnification: float = 1.0,
):
    """A Volume object reading ``vdb_path``, with a TF material; all or nothing.

    magnification : how many times larger than its file the volume is placed
    (``Volume.magnification``), kept on the object for its scale bar.

    label_ids : the IDs of a label map (the object shows them nearest-sampled, a colour each;
    its material reads their mask grids), or None for a scalar field.

    statistics : optional ``ValueStatistics`` shown in the panel.
    If any step fails, every datablock made so far is removed again, so the
    scene is left as it was.
    """
    import bpy

    made = []
    try:
        data = bpy.data.volumes.new(name)
        made.append((bpy.data.volumes, data))
        data.filepath = str(Path(vdb_path).resolve())
        # Blender's defaults would make Cycles treat voxels below an absolute 0.001 as empty
        # space (data in small units, 1e-6 kg/m^3, would vanish) and quantise the grid to half
        # floats. Every active voxel counts, at float32 as in the VDB and in Mitsuba's grids.
        data.render.clipping = 0.0
        data.render.precision = "FULL"
        inside = inside_grid_of(vdb_path, grid_name)  # an FE field with holes: interpolated within them
        material = build_volume_material(f"{name} TF", grid_name, tf, style, anisotropy, inside_grid=inside)
        if label_ids is not None:
            tf = LabelTable(tuple((k, palette_color(n), True) for n, k in enumerate(label_ids)))
            update_label_material(material, grid_name, tf, style, anisotropy)
        made.append((bpy.data.materials, material))
        data.materials.append(material)
        obj = bpy.data.objects.new(name, data)
        made.append((bpy.data.objects, obj))
        settings = obj.volviz
        with bulk_edit():
            settings.is_volume = True
            settings.field_name = grid_name
            settings.style = style
            settings.anisotropy = anisotropy
            if label_ids is not None:
                settings.is_labels = True
                settings.max_extinction = tf.extinction
                for label, rgb, _visible in tf.labels:
                    item = settings.labels.add()
                    item.label_id, item.name, item.color = label, f"Label {label}", rgb
            else:
                apply_transfer_function(settings, tf, preset)
            if source is not None:
                settings.source = str(source)
            settings.units = units
            settings.magnification = magnification
            if statistics is not None:
                settings.data_min, settings.data_max = statistics.minimum, statistics.maximum
                settings.histogram = statistics.sparkline()
                obj["volviz_histogram"] = list(statistics.fine_counts)
                obj["volviz_histogram_range"] = list(statistics.fine_range)
                settings.source_dtype = statistics.dtype
                settings.masked_voxels = statistics.masked_voxels
        if label_ids is None:
            made.append((bpy.data.node_groups, tf_widgets.ensure_editor(obj)))
        refresh_material(obj)  # with what the settings cut (the bounds of a VDB's ring: clip_of)
        collection.objects.link(obj)
        return obj
    except BaseException:
        for store, block in reversed(made):
            store.remove(block)
        raise


def box_corners(obj) -> np.ndarray:
    """(8, 3) world corners of a Volume object's box: for a VolViz volume the box its VDB is
    drawn over at the scene's frame (``vdb_read.read_vdb_box``, from the file's metadata),
    else Blender's bounding box (which rounds a grid out to OpenVDB's 8^3 leaves)."""
    from .vdb_read import read_vdb_box

    m = np.array(obj.matrix_world)
    path = volume_file_at(obj) if is_volviz_volume(obj) and obj.data.filepath else None
    if path is not None and path.is_file():
        unit = read_vdb_box(path, obj.volviz.field_name or None).drawn
        cube = np.array([[x, y, z, 1.0] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
        local = (cube @ np.asarray(unit).T)[:, :3]
    else:
        local = np.array([tuple(v) for v in obj.bound_box], dtype=np.float64)
    return local @ m[:3, :3].T + m[:3, 3]


def is_volviz_volume(obj) -> bool:
    """A Blender Volume object that VolViz made (``volviz.is_volume``); False for None and
    for any other datablock."""
    import bpy

    return isinstance(obj, bpy.types.Object) and obj.type == "VOLUME" and obj.volviz.is_volume


def active_volume(context):
    """The context's active object when it is a VolViz volume, else None."""
    obj = context.active_object
    return obj if is_volviz_volume(obj) else None


def is_previewed(obj) -> bool:
    """A VolViz volume the GPU preview draws."""
    return is_volviz_volume(obj) and obj.volviz.show_preview


def remove_objects(objects) -> None:
    """Remove objects with their data (Volume or mesh) and materials: undoing a failed import."""
    import bpy

    for obj in reversed(list(objects)):
        data = obj.data
        materials = list(getattr(data, "materials", []))
        editor = obj.volviz.tf_editor
        bpy.data.objects.remove(obj)
        if editor is not None and editor.users == 0:
            bpy.data.node_groups.remove(editor)
        if isinstance(data, bpy.types.Volume):
            bpy.data.volumes.remove(data)
        elif isinstance(data, bpy.types.Mesh):
            bpy.data.meshes.remove(data)
        for material in materials:
            if material is not None:
                bpy.data.materials.remove(material)


def load_transfer_function_file(obj, path) -> TransferFunction:
    """Apply a TF JSON file to an object (its bands too, when the file has them)."""
    path = Path(path)
    tf = TransferFunction.from_json(path)
    data = json.loads(path.read_text())
    settings = obj.volviz
    with bulk_edit():
        apply_transfer_function(settings, tf)
        if data.get("bands"):
            settings.bands.clear()
            for spec in data["bands"]:
                band = settings.bands.add()
                for key in ("centre", "width", "hue_scale", "hue_shift", "opacity"):
                    setattr(band, key, float(spec[key]))
            settings.max_extinction = float(data.get("max_extinction", settings.max_extinction))
            settings.use_bands = True
    refresh_material(obj)  # the ramp and curve follow at the next reconcile (tf_editor)
    return tf
