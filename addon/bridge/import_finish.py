"""The one way a particle or mesh import ends: write the resampled volumes as
OpenVDB, make the Volume object (the first field shown, the default transfer
function over its range), record its source on it and, optionally, one object
more for context (the particles as points, the mesh's surface). A failure while
making Blender data removes what was made: the scene is left as it was."""

from __future__ import annotations

import time
from pathlib import Path

from ...core import defaults
from .import_grid import object_with_default_tf
from .vdb_write import vdb_output_path, write_vdb, write_vector_vdb
from .volume_object import remove_objects


def finish_import(
    result,
    *,
    path,
    vdb_path=None,
    collection=None,
    source_key: str,
    source_record,
    preset: str = defaults.PRESET,
    context_object=None,
    log_scale: bool = False,
):
    """Write ``result.volumes`` (and ``result.vectors`` as vector grids) to ``vdb_path``
    (default: beside ``path``) and, with a
    collection, link the objects; returns ``result`` with ``vdb_path``, ``object_names``
    and the write time set.

    source_record : () -> the JSON stored on the object under ``source_key``.
    context_object : (collection, volume object's name) -> one more object, or None.
    log_scale : the object's TF over log10 of the values (``core.volume_tf.log_range``).
    """
    path = Path(path)
    vdb_path = vdb_output_path(path, vdb_path)
    t = time.perf_counter()
    if getattr(result, "vectors", None):
        write_vector_vdb(vdb_path, result.vectors, result.volumes)
    else:
        write_vdb(vdb_path, result.volumes)
    result.timings["write"] = time.perf_counter() - t
    result.vdb_path = vdb_path
    if collection is None:
        return result
    made = []
    try:
        obj = object_with_default_tf(
            collection,
            vdb_path,
            result.volumes[0],
            path.name.split(".")[0],
            preset=preset,
            source=path,
            log_scale=log_scale,
        )
        made.append(obj)
        obj[source_key] = source_record()
        if context_object is not None:
            made.append(context_object(collection, obj.name))
    except BaseException:
        remove_objects(made)
        raise
    result.object_names = [o.name for o in made]
    return result
