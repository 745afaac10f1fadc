"""Import a finite-element mesh into Blender: scan-convert the fields in use onto
a grid (the GPU pass or the CPU reference, ``core.mesh_pipeline``), write OpenVDB,
make one Volume object with a grid per field and, optionally, the mesh's outer
surface for context.

``import_fe_mesh`` is the Python API behind the operator and ``volviz resample-fe``;
``convert_field`` adds a field later.
"""

from __future__ import annotations

import bpy
import numpy as np

from ...core import defaults
from ...core.fe_surface import outer_faces
from ...core.mesh_pipeline import MeshResult, mesh_steps, source_record
from ...core.progress import run_with_progress
from .fields_on_demand import add_field
from .import_finish import finish_import
from .resample_passes import fe_pass

SOURCE_KEY = "volviz_mesh"  # object custom property: JSON of the mesh source, grid and fields


def convert(path, backend: str = defaults.BACKEND, show_progress: bool = False, **options) -> MeshResult:
    """Run the mesh pipeline on ``backend`` (``mesh_steps``' options); a MeshResult."""
    return run_with_progress(mesh_steps(path, fe_pass(backend), **options), "resample-fe", show=show_progress)


def finish_mesh_import(
    result: MeshResult, *, path, vdb_path=None, collection=None, surface: bool = False, preset: str = defaults.PRESET
) -> MeshResult:
    """Write the VDB and make the objects (``import_finish``), the source recorded."""

    def surface_object(collection, name):
        return _surface_object(collection, f"{name} surface", result.mesh)

    return finish_import(
        result,
        path=path,
        vdb_path=vdb_path,
        collection=collection,
        source_key=SOURCE_KEY,
        source_record=lambda: source_record(path, result),
        preset=preset,
        context_object=surface_object if surface else None,
    )


def _surface_object(collection, name, mesh):
    """The mesh's outer surface (faces used by exactly one cell) as a Blender mesh."""
    faces = outer_faces(mesh)
    used = np.unique(np.concatenate(faces)) if faces else np.zeros(0, np.int64)
    remap = np.full(len(mesh.points), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    data = bpy.data.meshes.new(name)
    try:
        data.from_pydata(mesh.points[used].tolist(), [], [remap[list(f)].tolist() for f in faces])
        data.update()
        obj = bpy.data.objects.new(name, data)
    except BaseException:
        bpy.data.meshes.remove(data)
        raise
    obj.display_type = "WIRE"
    collection.objects.link(obj)
    return obj


def import_fe_mesh(
    path,
    vdb_path=None,
    *,
    fields=None,
    vectors=(),
    resolution=defaults.RESOLUTION,
    voxel_size=None,
    bounds=None,
    backend=defaults.BACKEND,
    format_name=None,
    collection=None,
    surface=False,
    show_progress: bool = False,
) -> MeshResult:
    """Scan-convert ``path`` and write ``vdb_path`` (default: beside the input); with a
    collection, link a Volume object showing the first field. Nothing is made in
    Blender when any step fails."""
    result = convert(
        path,
        backend,
        show_progress,
        fields=fields,
        vectors=tuple(vectors),
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        format_name=format_name,
    )
    return finish_mesh_import(result, path=path, vdb_path=vdb_path, collection=collection, surface=surface)


def convert_field(obj, field_name: str, backend: str = defaults.BACKEND) -> MeshResult | None:
    """Show one more field of an imported mesh, converting it onto its grid first when
    needed (``fields_on_demand.add_field``: the fields already there stay)."""

    def convert_onto(record, grid):
        return convert(record["path"], backend, fields=(field_name,), grid=grid)

    return add_field(obj, SOURCE_KEY, "mesh", field_name, convert_onto)
