"""Resampling SPH particles and FE meshes to volumes, as ``volviz resample-sph`` /
``resample-fe`` and ``volviz.resample_sph`` / ``resample_fe`` do (runs in the Blender session
when the backend is the GPU pass). The options are the command line's, by the same names."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..core import defaults
from ..core.errors import OptionError
from ..core.particle_pipeline import ParticleSource
from ..core.particles import Particles
from ..core.sph_deposit import quality_settings
from ..core.sph_estimates import DEFAULT_NEIGHBOURS
from ..core.vector_fields import carried_vector
from .resampled import Resampled

SMOOTHING_DEFAULT = "knn"


@dataclass(frozen=True)
class ParticleArrays:
    """Particles held in memory as a pipeline's source (``ParticleSource``'s interface)."""

    particles: Particles
    smoothing: str = SMOOTHING_DEFAULT
    neighbours: int = DEFAULT_NEIGHBOURS

    @property
    def path(self):
        return self.particles.path

    def read(self, notes: list) -> Particles:
        return self.particles


def sph_settings(
    quality="default", *, kernel=None, normalize=False, min_weight=None, level_h=None, box_h=None, subsamples=None
):
    """The DepositSettings of a --quality preset, the knobs given explicitly over it
    (``level_h`` 0: never build coarse levels)."""
    from ..core.sph_deposit import DepositSettings

    explicit = {}
    if level_h is not None:
        explicit["level_h"] = level_h if level_h > 0 else math.inf
    if box_h is not None:
        explicit["box_h"] = box_h
    if subsamples is not None:
        explicit["subsamples"] = subsamples
    return quality_settings(
        quality,
        kernel=kernel or DepositSettings.kernel,
        normalize=normalize,
        min_weight=DepositSettings.min_weight if min_weight is None else min_weight,
        **explicit,
    )


def sph_source(particles, *, format=None, columns=None, part_type=0, smoothing=SMOOTHING_DEFAULT, neighbours=None):
    """Where the particles come from: a file (read with ``format``, ``columns``,
    ``part_type``) or ``Particles`` in memory; ``smoothing`` and ``neighbours`` estimate the
    smoothing lengths a file lacks."""
    neighbours = DEFAULT_NEIGHBOURS if neighbours is None else neighbours
    if isinstance(particles, Particles):
        return ParticleArrays(particles, smoothing, neighbours)
    return ParticleSource(str(particles), format, dict(columns or {}), part_type, smoothing, neighbours)


def grid_size(resolution, voxel_size):
    """(resolution, voxel_size) with the default resolution where neither is given."""
    if resolution is not None and voxel_size is not None:
        raise OptionError("give --resolution or --voxel-size, not both", element="command line")
    if resolution is None and voxel_size is None:
        return defaults.RESOLUTION, None
    return resolution, voxel_size


def resample_particles(
    source,
    settings,
    *,
    fields=("density",),
    vectors=(),
    resolution=None,
    voxel_size=None,
    bounds=None,
    backend=defaults.BACKEND,
):
    """The particles of ``source`` (``sph_source``) resampled with ``settings`` (``vectors``:
    particle vectors kept as vectors, their mass-weighted means); a ParticleResult. A progress
    bar (the command line's, or the notebook's)."""
    from ..addon.bridge.import_particles import resample

    resolution, voxel_size = grid_size(resolution, voxel_size)
    return resample(
        source,
        backend,
        show_progress=True,
        fields=tuple(fields),
        vectors=tuple(vectors),
        settings=settings,
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
    )


def resample_mesh(
    path,
    *,
    fields=None,
    vectors=(),
    resolution=None,
    voxel_size=None,
    bounds=None,
    backend=defaults.BACKEND,
    format=None,
    time_step=None,
):
    """The FE mesh of ``path`` scan-converted (its fields, default the first; ``vectors`` kept
    as vectors); a MeshResult."""
    from ..addon.bridge.import_mesh import convert

    resolution, voxel_size = grid_size(resolution, voxel_size)
    return convert(
        path,
        backend,
        show_progress=True,
        fields=tuple(fields) if fields else None,
        vectors=tuple(vectors),
        resolution=resolution,
        voxel_size=voxel_size,
        bounds=bounds,
        format_name=format,
        time_step=time_step,
    )


def resampled(result) -> Resampled:
    """A pipeline's result (ParticleResult, MeshResult) as the library returns it."""
    return Resampled(
        {v.field_name: v for v in result.volumes},
        result.report.as_dict(),
        {"origin": list(result.grid.origin), "voxel_size": list(result.grid.spacing), "shape": list(result.grid.shape)},
        dict(result.timings),
        {
            v.field_name: v
            for v in [*getattr(result, "vectors", ()), *filter(None, map(carried_vector, result.volumes))]
        },
    )


def resampled_particles(source, settings, **options) -> Resampled:
    """``resample_particles`` as the library returns it."""
    return resampled(resample_particles(source, settings, **options))


def resampled_mesh(path, **options) -> Resampled:
    """``resample_mesh`` as the library returns it."""
    return resampled(resample_mesh(path, **options))
