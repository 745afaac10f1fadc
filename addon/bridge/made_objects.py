"""The end every maker of a VolViz object shares (streamlines, glyphs, pathline points): the
record of what made it, its placement and its link into the scene; and, when any step failed,
the removal of what was made (the scene left as it was)."""

from __future__ import annotations

import json


def link_made(obj, collection, key: str, record=None, matrix_world=None):
    """``obj`` with ``record`` (a dict, as JSON) under ``key``, placed at ``matrix_world``
    (unless None), linked into ``collection``."""
    obj[key] = json.dumps(record or {})
    if matrix_world is not None:
        obj.matrix_world = matrix_world
    collection.objects.link(obj)
    return obj


def discard(made) -> None:
    """Remove the datablocks ``made`` (objects first, then node groups and data: meshes,
    hair curves) in the reverse order of their making."""
    import bpy

    stores = {
        bpy.types.Object: bpy.data.objects,
        bpy.types.GeometryNodeTree: bpy.data.node_groups,
        bpy.types.Mesh: bpy.data.meshes,
        bpy.types.Curves: bpy.data.hair_curves,
    }
    for item in sorted(reversed(made), key=lambda item: not isinstance(item, bpy.types.Object)):
        for kind, store in stores.items():
            if isinstance(item, kind):
                store.remove(item)
                break
