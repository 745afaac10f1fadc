"""Import SPH particles into Blender: resample the fields in use onto a grid (the
GPU pass or the CPU reference, ``core.particle_pipeline``), write OpenVDB, make
one Volume object with a grid per field (and optionally the particles as points).

``import_particles`` is the Python API (the operator, ``volviz resample-sph``,
the bake and the tests call it); ``resample_field`` adds a field later.
"""

from __future__ import annotations

import math
from pathlib import Path

import bpy
import numpy as np

from ...core import defaults
from ...core.particle_pipeline import ParticleResult, ParticleSource, particle_steps, source_of_record, source_record
from ...core.particles import DENSITY_FIELD
from ...core.progress import run_with_progress
from ...core.sph_deposit import DepositSettings
from ...core.sph_estimates import DEFAULT_NEIGHBOURS
from .fields_on_demand import add_field
from .import_finish import finish_import
from .resample_passes import sph_pass

SOURCE_KEY = "volviz_particles"  # object custom property: JSON of the source and settings


def resample(source: ParticleSource, backend: str = defaults.BACKEND, show_progress: bool = False, **options):
    """Run the particle pipeline on ``backend`` (``particle_steps``' options); a ParticleResult."""
    steps = particle_steps(source, sph_pass(backend), **options)
    return run_with_progress(steps, "resample-sph", show=show_progress, stage="resample")


def finish_particle_import(
    result: ParticleResult,
    *,
    path,
    source: ParticleSource,
    settings: DepositSettings,
    vdb_path=None,
    collection=None,
    point_cloud: bool = False,
    preset: str = defaults.PRESET,
    log_scale: bool = False,
) -> ParticleResult:
    """Write the VDB and make the objects (``import_finish``; ``log_scale``: the TF over log10
    of the values), the source recorded."""

    def record():
        fields = [v.field_name for v in result.volumes]
        return source_record(source, settings, result.grid, fields, result.particles.field_names())

    def points(collection, name):
        return _points_object(collection, f"{name} particles", result.particles)

    return finish_import(
        result,
        path=path,
        vdb_path=vdb_path,
        collection=collection,
        source_key=SOURCE_KEY,
        source_record=record,
        preset=preset,
        context_object=points if point_cloud else None,
        log_scale=log_scale,
    )


def import_particles(
    path,
    vdb_path=None,
    *,
    format_name=None,
    columns=None,
    fields=(DENSITY_FIELD,),
    vectors=(),
    kernel_name: str = "cubic",
    resolution: int | None = defaults.RESOLUTION,
    voxel_size=None,
    bounds=None,
    normalize: bool = False,
    backend: str = defaults.BACKEND,
    level_h: float = DepositSettings.level_h,
    subsamples: int = DepositSettings.subsamples,
    box_h: float = DepositSettings.box_h,
    smoothing: str = "knn",
    neighbours: int = DEFAULT_NEIGHBOURS,
    collection=None,
    point_cloud: bool = False,
    preset: str = defaults.PRESET,
    show_progress: bool = False,
) -> ParticleResult:
    """Resample ``path`` and write ``vdb_path`` (default: beside the input); with a
    collection, link a Volume object showing the first field (the others are grids of it).
    ``vectors``: particle vector fields kept as vectors (mass-weighted means, Vec3s grids).
    Nothing is made in Blender when any step fails."""
    source = ParticleSource(str(path), format_name, dict(columns or {}), smoothing=smoothing, neighbours=neighbours)
    settings = DepositSettings(
        kernel=kernel_name,
        normalize=normalize,
        level_h=level_h if level_h else math.inf,
        subsamples=subsamples,
        box_h=box_h,
    )
    result = resample(
        source,
        backend,
        show_progress,
        fields=tuple(fields),
        vectors=tuple(vectors),
        settings=settings,
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
    )
    return finish_particle_import(
        result,
        path=Path(path),
        source=source,
        settings=settings,
        vdb_path=vdb_path,
        collection=collection,
        point_cloud=point_cloud,
        preset=preset,
    )


def _points_object(collection, name: str, particles):
    """The particles as a vertex-only mesh with a 'radius' (= h) attribute and each vector field
    (velocities, ...) as a vector attribute of its name (for glyphs on the particles)."""
    mesh = bpy.data.meshes.new(name)
    try:
        mesh.vertices.add(particles.count)
        mesh.vertices.foreach_set("co", particles.positions.astype(np.float32).ravel())
        radius = mesh.attributes.new("radius", "FLOAT", "POINT")
        radius.data.foreach_set("value", particles.smoothing_lengths.astype(np.float32))
        for field_name, values in particles.fields.items():
            if values.ndim == 2 and field_name not in mesh.attributes:
                layer = mesh.attributes.new(field_name, "FLOAT_VECTOR", "POINT")
                layer.data.foreach_set("vector", values.astype(np.float32).ravel())
        mesh.update()
        obj = bpy.data.objects.new(name, mesh)
    except BaseException:
        bpy.data.meshes.remove(mesh)
        raise
    collection.objects.link(obj)
    return obj


def resample_field(
    obj, field_name: str, backend: str = defaults.BACKEND, show_progress: bool = False
) -> ParticleResult | None:
    """Show one more field of an imported particle object, resampling it onto its grid
    first when needed (``fields_on_demand.add_field``: the fields already there stay)."""

    def convert(record, grid):
        source, settings = source_of_record(record)
        return resample(source, backend, show_progress, fields=(field_name,), settings=settings, grid=grid)

    return add_field(obj, SOURCE_KEY, "particle", field_name, convert)
