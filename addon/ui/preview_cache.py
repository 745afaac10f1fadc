"""GPU copies of the volumes the viewport preview draws, one per object.

Loaded lazily from the object's VDB file on first draw and kept until the
file, the grid or the object changes. Transfer-function edits only
re-upload the small LUT texture.
"""

from __future__ import annotations

from ...gpu_shaders.raymarch import VolumeResources
from ...operators.vdb_files import read_vdb
from ...operators.volume_object import transfer_function_of
from ..errors import VolVizError

# object session_uid -> (key, VolumeResources or None when loading failed)
_cache: dict = {}


def _key(obj):
    return (obj.data.filepath, obj.volviz.field_name)


def resources_for(obj) -> VolumeResources | None:
    """The object's GPU volume, or None when its file cannot be read (error kept, not raised)."""
    import bpy

    key = _key(obj)
    entry = _cache.get(obj.session_uid)
    if entry is not None and entry[0] == key:
        return entry[1]
    try:
        volume = read_vdb(bpy.path.abspath(obj.data.filepath), obj.volviz.field_name or None)[0]
        resources = VolumeResources.create(volume, transfer_function_of(obj.volviz))
    except VolVizError as err:
        print(f"VolViz preview: {obj.name}: {err}")
        resources = None
    _cache[obj.session_uid] = (key, resources)
    return resources


def transfer_function_changed(obj, tf) -> None:
    entry = _cache.get(obj.session_uid)
    if entry is not None and entry[1] is not None:
        entry[1].set_transfer_function(tf)


def clear() -> None:
    _cache.clear()
