"""Blender Volume objects backed by VolViz VDB files."""

from __future__ import annotations

from pathlib import Path

from ..addon.transfer_function import PRESETS, TransferFunction
from .cycles_material import build_volume_material


def create_volume_object(
    collection,
    vdb_path,
    grid_name: str,
    tf: TransferFunction,
    name: str,
    preset: str = "grey_ramp",
    style: str = "scattering",
):
    """A Volume object reading ``vdb_path``, with a TF material; all or nothing.

    If any step fails, every datablock made so far is removed again, so the
    scene is left as it was.
    """
    import bpy

    made = []
    try:
        data = bpy.data.volumes.new(name)
        made.append((bpy.data.volumes, data))
        data.filepath = str(Path(vdb_path).resolve())
        material = build_volume_material(f"{name} TF", grid_name, tf, style)
        made.append((bpy.data.materials, material))
        data.materials.append(material)
        obj = bpy.data.objects.new(name, data)
        made.append((bpy.data.objects, obj))
        settings = obj.volviz
        settings.is_volume = True
        settings.field_name = grid_name
        settings.preset = preset
        settings.style = style
        settings.value_min, settings.value_max = tf.value_range
        settings.max_extinction = tf.max_extinction
        collection.objects.link(obj)
        return obj
    except BaseException:
        for store, block in reversed(made):
            store.remove(block)
        raise


def transfer_function_of(settings) -> TransferFunction:
    """The core TF described by an object's ``volviz`` settings."""
    return PRESETS[settings.preset]((settings.value_min, settings.value_max), settings.max_extinction)
