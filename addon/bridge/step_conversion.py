"""One step of a series bake: convert its file to Volumes (a grid read, particles
resampled, a mesh scan-converted) and write its VDB atomically. The serial bake and
each Dask task (``dask_bake``) run this; only the bake itself writes the manifest."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from ...core.bake_options import BakeOptions
from ...core.errors import VolVizError
from ...core.particle_pipeline import ParticleSource
from ...core.particles import DENSITY_FIELD
from ...core.sph_deposit import DepositSettings
from .import_grid import read_volumes
from .import_mesh import convert
from .import_particles import resample
from .vdb_write import write_vdb


def convert_step(path: Path, kind: str, options: BakeOptions, series_name: str = "volume", part=None) -> list:
    """The Volumes of one step. Grids named after their file (single-array formats) take
    the series' name, so every step has the same grid names."""
    fields = options.fields
    if kind == "grid":
        stem = path.name.split(".")[0]
        step_options = {} if part is None else {"time_step": part}  # a step of a 4D file
        volumes = [
            dataclasses.replace(v, field_name=series_name) if v.field_name in (stem, path.stem) else v
            for v in read_volumes(path, voxel_size=options.voxel_size, origin=options.origin, **step_options)
        ]
        if fields:
            volumes = [v for v in volumes if v.field_name in fields]
            if not volumes:
                raise VolVizError(f"none of the fields {list(fields)}", path=path, element="fields")
        return volumes
    if kind == "particles":
        settings = DepositSettings(kernel=options.kernel, normalize=options.normalize)
        source = ParticleSource(str(path))
        fields = fields or (DENSITY_FIELD,)
        return resample(source, options.backend, fields=fields, settings=settings, **options.grid_options()).volumes
    return convert(path, options.backend, fields=fields, time_step=part, **options.grid_options()).volumes


def convert_and_write(path, kind: str, options: BakeOptions, stem: str, part, target) -> list:
    """Convert one step and write its VDB atomically (temp + rename); the box corners the
    manifest records. The serial bake and each Dask task run this."""
    volumes = convert_step(Path(path), kind, options, stem, part)
    write_vdb(target, volumes)
    return box_corners(volumes)


def box_corners(volumes) -> list:
    """The 8 corners of the axis-aligned box around every volume of a step (for framing)."""
    points = np.concatenate([v.world_corners() for v in volumes])
    lo, hi = points.min(axis=0), points.max(axis=0)
    return [[(lo, hi)[a][0], (lo, hi)[b][1], (lo, hi)[c][2]] for a in (0, 1) for b in (0, 1) for c in (0, 1)]
