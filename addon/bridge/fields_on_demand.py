"""Fields converted on demand for volumes made from particles or meshes.

Such an object records its source, grid and converted fields as JSON in a custom
property (``import_particles.SOURCE_KEY``, ``import_mesh.SOURCE_KEY``). Choosing a
field in the panel shows it; one not yet on the grid is converted first, onto the
same grid, and added to the object's VDB beside the grids already there (which
are not converted again).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...core.errors import VolVizError
from ...core.sph_grid import ResampleGrid, grid_of_record
from ...core.value_statistics import value_statistics
from ...core.volume import Volume
from .vdb_read import read_vdb, read_vdb_vectors
from .vdb_write import write_vdb, write_vector_vdb


def source_record(obj, key: str, what: str) -> dict:
    if key not in obj:
        raise VolVizError(f"not a VolViz {what} volume (no {what} source recorded)", element=obj.name)
    return json.loads(obj[key])


def place_on_grid(volume: Volume, grid: ResampleGrid, active=None, zeros_inside: bool = False) -> Volume:
    """A grid read back from the VDB (active bounding box only) placed on the full grid again."""
    data = np.zeros(grid.shape, dtype=np.float32)
    offset = np.rint(np.linalg.solve(grid.index_to_world, volume.index_to_world)[:3, 3]).astype(int)
    sx, sy, sz = volume.shape
    ox, oy, oz = offset
    if volume.data.any():
        data[ox : ox + sx, oy : oy + sy, oz : oz + sz] = volume.data
    return Volume(
        data,
        grid.index_to_world,
        field_name=volume.field_name,
        units=volume.units,
        active=active,
        zeros_inside=zeros_inside,
    )


def show_field(obj, volume: Volume) -> None:
    """Make the object show ``volume``'s field: the TF keeps its colours and takes the
    field's robust range; the panel's data statistics follow."""
    from .object_material import refresh_material
    from .tf_settings import bulk_edit

    stats = value_statistics(volume)
    settings = obj.volviz
    with bulk_edit():
        settings.field_name = volume.field_name
        settings.value_min, settings.value_max = stats.robust_range()
        settings.data_min, settings.data_max = stats.minimum, stats.maximum
        settings.histogram = stats.sparkline()
        obj["volviz_histogram"] = list(stats.fine_counts)
        obj["volviz_histogram_range"] = list(stats.fine_range)
    refresh_material(obj)


def add_field(obj, key: str, what: str, field_name: str, convert):
    """Show ``field_name``; convert it first when it is not on the grid yet.

    convert : (record, grid) -> a result with ``volumes`` (the new field, on ``grid``).
    Returns that result, or None when the field was already there. The grids already in
    the VDB are kept as they are (with the new field's inside mask where it has one).
    """
    import bpy

    record = source_record(obj, key, what)
    vdb_path = Path(bpy.path.abspath(obj.data.filepath))
    if field_name in record["fields"]:
        show_field(obj, read_vdb(vdb_path, field_name)[0])
        return None
    grid = grid_of_record(record["grid"])
    result = convert(record, grid)
    new = result.volumes[0]
    existing = [place_on_grid(v, grid, new.active, new.zeros_inside) for v in read_vdb(vdb_path)]
    vectors = read_vdb_vectors(vdb_path, none_ok=True)
    if vectors:
        write_vector_vdb(vdb_path, vectors, existing + result.volumes)
    else:
        write_vdb(vdb_path, existing + result.volumes)
    record["fields"].append(field_name)
    obj[key] = json.dumps(record)
    obj.data.filepath = obj.data.filepath  # reload the grids
    show_field(obj, new)
    result.vdb_path = vdb_path
    return result


def field_menu(key: str, verb: str):
    """An EnumProperty items callback listing the recorded source's fields."""
    held: list = []  # Blender keeps only pointers to dynamic enum strings: hold them here

    def items(self, context):
        obj = context.object if context else None
        record = json.loads(obj[key]) if obj is not None and key in obj else {}
        done = set(record.get("fields", []))
        names = record.get("available") or sorted(done) or ["none"]
        held[:] = [
            (n, n, "on the grid: show it" if n in done else f"{verb} onto the grid, then show it") for n in names
        ]
        return held

    return items


class AddFieldOperator:
    """Mixin of the operators that show one more field of a particle or mesh volume:
    available on objects that record a source under ``source_key``; ``add_field(obj,
    field_name)`` (``import_particles.resample_field``, ``import_mesh.convert_field``)
    does the work, a VolVizError is reported and cancels."""

    bl_options = {"REGISTER", "UNDO"}
    source_key = ""

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and cls.source_key in obj

    def execute(self, context):
        try:
            self.add_field(context.object, self.field_name)
        except VolVizError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        return {"FINISHED"}
