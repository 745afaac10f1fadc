"""Reading a file into Volumes for the library and ``volviz info``: every reader VolViz has
runs without Blender; an OpenVDB file is read through Blender's openvdb (the session)."""

from __future__ import annotations

import dataclasses

from ..core.errors import OptionError
from ..core.label_maps import label_ids
from ..core.vdb_placement import is_vdb, magnified_for_vdb


def reader_options(
    *,
    format=None,
    voxel_size=None,
    origin=None,
    field=None,
    nonfinite="refuse",
    scale=None,
    series_uid=None,
    time_step=None,
    level=None,
    shape=None,
    dtype=None,
    byte_order="little",
    header_bytes=0,
) -> dict:
    """The readers' keyword arguments of the options the command line and the library share
    (named as the command line's flags: ``format`` for --format, ``field`` for --field)."""
    options = {
        "format_name": format,
        "voxel_size": voxel_size,
        "origin": origin,
        "field_name": field,
        "nonfinite": nonfinite,
        "scale": scale,
    }
    if series_uid:
        options["series_uid"] = series_uid
    if time_step is not None:
        options["time_step"] = time_step
    if level is not None:
        options["level"] = level
    if shape is not None:
        options.update(shape=tuple(shape), dtype=dtype, byte_order=byte_order, header_bytes=header_bytes)
    elif format == "raw":
        raise OptionError("raw input needs --shape NX NY NZ and --dtype", element="--shape")
    return options


def read_volumes(path, *, sparse: bool = False, progress: bool = False, labels=None, **options) -> list:
    """The Volumes of any file VolViz reads, placed as an import places them (in metres,
    voxels too small for OpenVDB magnified: ``core.vdb_placement``). ``options``:
    ``reader_options``' result. An OpenVDB file is read in the Blender session (``sparse``:
    a cloud too big for its dense box as its stored bricks). ``labels``: every field read as a
    label map (True), none (False) or as the file says (None)."""
    if is_vdb(path, options.get("format_name")):
        from . import session

        read = ("addon.bridge.import_grid", "read_volumes")
        volumes = session.call(*read, path, sparse=sparse, progress=progress, **options)
    else:
        from ..core.readers import read_grid

        volumes = [magnified_for_vdb(v) for v in read_grid(path, **options)]
    if labels is not None:
        volumes = [dataclasses.replace(v, labels=bool(labels)) for v in volumes]
    for v in volumes:
        if v.labels:
            label_ids(v.data, path=path, element=v.field_name)  # integer IDs, or an error naming the file
    return volumes


def only_field(volumes: list, path, choose: str, element: str | None = "field"):
    """The one volume of a file's ``volumes``; several refused, naming them and how to
    ``choose`` one (the caller's words: "probe one with --field")."""
    if len(volumes) > 1:
        names = ", ".join(v.field_name for v in volumes)
        raise OptionError(f"holds {len(volumes)} fields ({names}): {choose}", path=path, element=element)
    return volumes[0]
