"""GPU copies of the volumes the viewport preview draws, one per object.

Loaded lazily from the object's VDB file on first draw, at the finest level
the GPU holds, and kept until the file or the grid changes. A
transfer-function edit only re-uploads the small LUT texture: each draw
compares the object's current TF with the one on the GPU.
"""

from __future__ import annotations

import time

from ...gpu_shaders.raymarch import VolumeResources
from ...gpu_shaders.volume_fit import fit_to_gpu
from ...operators.vdb_files import read_vdb
from ...operators.volume_object import transfer_function_of, volume_file_at
from ..errors import VolVizError
from .step_prefetch import PREFETCHER, STATS

# object session_uid -> (key, VolumeResources or None when loading failed)
_cache: dict = {}


def _key(obj):
    """The file shown now (a sequence's numbered file follows the frame) and the field."""
    return (str(volume_file_at(obj)), obj.volviz.field_name)


def resources_for(obj) -> VolumeResources | None:
    """The object's GPU volume with its current TF, or None when its file or TF is unusable."""
    try:
        tf = transfer_function_of(obj.volviz)
    except VolVizError:
        return None  # e.g. Min >= Max while typing
    key = _key(obj)
    entry = _cache.get(obj.session_uid)
    if entry is None or entry[0] != key:
        try:
            if key[0] == "None":
                raise VolVizError("no file at this frame (outside the sequence)", element=obj.name)
            if obj.data.is_sequence:
                # A movie: the step was (or is being) decoded ahead by the frame handler.
                volume, level = PREFETCHER.take(key)
            else:
                volume, level = fit_to_gpu(read_vdb(key[0], obj.volviz.field_name or None)[0])
            t = time.perf_counter()
            entry = (key, VolumeResources.create(volume, tf))
            if obj.data.is_sequence:
                STATS.upload_s = time.perf_counter() - t
            if obj.volviz.preview_level != level:
                obj.volviz.preview_level = level
        except VolVizError as err:
            print(f"VolViz preview: {obj.name}: {err}")
            entry = (key, None)
        _cache[obj.session_uid] = entry
    resources = entry[1]
    if resources is not None and resources.tf != tf:
        resources.set_transfer_function(tf)
    return resources


def shown_shape(obj) -> tuple | None:
    """The grid shape the preview draws for ``obj`` if it is loaded already (never loads)."""
    entry = _cache.get(obj.session_uid)
    if entry is None or entry[1] is None:
        return None
    return tuple(entry[1].volume.shape)


def clear() -> None:
    _cache.clear()
