"""The SPH import pipeline without Blender: read the particles, estimate what the
file lacks (smoothing lengths, densities), plan the deposit and run it with the
pass the caller hands in (the GPU compute pass, or ``cpu_resample``, the NumPy
reference), as a generator of ``(stage, done, total)`` steps that returns a
``ParticleResult``. The modal operator shows progress and cancels between the
steps, the command line draws a bar (``progress.run_with_progress``).

A particle volume records where it came from (``source_record``) so that a field
added later is resampled from the same file, onto the same grid, the same way.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import defaults
from .errors import MemoryLimit
from .memory_budget import SPH_BYTES_PER_PARTICLE, SPH_BYTES_PER_VOXEL, check_resample_fits
from .particle_readers import read_particles
from .particles import DENSITY_FIELD
from .progress import staged
from .sph_deposit import (
    DepositSettings,
    deposit_level_cpu,
    plan_deposit,
    resample_steps,
    vector_components,
    vector_request,
)
from .sph_estimates import DEFAULT_NEIGHBOURS, complete
from .sph_grid import ResampleGrid, ResampleResult, grid_record, make_grid, support_bounds
from .vector_fields import VectorVolume
from .volume import Volume

# What a refusal for memory suggests (``sph_out_of_core``).
OUT_OF_CORE_HINT = "an HDF5 snapshot resamples out of core within a budget: --memory-budget SIZE"
# Particles per step of the CPU reference (a progress step, and a point to cancel at).
CPU_CHUNK = 100_000


@dataclass(frozen=True)
class ParticleSource:
    """Where the particles come from and how they are read (stored on the object)."""

    path: str
    format_name: str | None = None
    columns: dict = field(default_factory=dict)
    part_type: int = 0
    smoothing: str = "knn"
    neighbours: int = DEFAULT_NEIGHBOURS

    def read(self, notes: list):
        return read_particles(
            self.path, format_name=self.format_name, columns=self.columns, notes=notes, part_type=self.part_type
        )


@dataclass
class ParticleResult(ResampleResult):
    particles: object = None  # the particles as read (and completed), for a point object


def cpu_resample(plan):
    """The CPU reference pass: yields (done, total) per chunk, returns (grids, report)."""
    return resample_steps(plan, deposit_level_cpu, CPU_CHUNK)


def particle_steps(
    source: ParticleSource,
    resample=cpu_resample,
    *,
    fields=(DENSITY_FIELD,),
    vectors=(),
    settings: DepositSettings | None = None,
    resolution: int | None = defaults.RESOLUTION,
    voxel_size=None,
    bounds=None,
    grid: ResampleGrid | None = None,
):
    """Yields (stage, done, total); returns a ParticleResult (volumes named by field).

    vectors : particle vector fields to resample as vectors (the mass-weighted mean,
        ``sph_deposit.vector_request``): each one a ``VectorVolume`` in ``result.vectors``
        and its magnitude, ``NAME_magnitude``, among the volumes.

    resample : plan -> a generator of (done, total) returning (grids, report): the GPU
        pass (``gpu_shaders.sph_deposit.resample_gpu_steps``) or ``cpu_resample``.
    grid : the grid to resample onto; else one over ``bounds`` (default: every
        particle's whole support) at ``resolution`` voxels along its longest side, or
        of ``voxel_size``.
    """
    settings = settings or DepositSettings()
    timings, notes = {}, []
    t = time.perf_counter()
    yield "read", 0, 1
    particles = source.read(notes)
    timings["read"] = time.perf_counter() - t
    for name in fields:
        if name != DENSITY_FIELD:
            particles.field_values(name)  # a clear error before any work for an unknown field
    vectors = {name: particles.vector_named(name) for name in dict.fromkeys(vectors)}  # asked -> the file's
    t = time.perf_counter()
    yield "estimate", 0, 1
    needs_density = any(f != DENSITY_FIELD for f in fields)
    if particles.smoothing_lengths is None or (needs_density and particles.densities is None):
        particles, estimated = complete(
            particles, method=source.smoothing, neighbours=source.neighbours, kernel_name=settings.kernel
        )
        notes += estimated
    timings["estimate"] = time.perf_counter() - t
    t = time.perf_counter()
    try:
        if grid is None:
            lo, hi = bounds if bounds is not None else support_bounds(particles)
            grid = make_grid(lo, hi, resolution=resolution, voxel_size=voxel_size)
        check_resample_fits(
            grid.shape,
            len(fields) + 3 * len(vectors),
            SPH_BYTES_PER_VOXEL,
            len(particles.masses) * SPH_BYTES_PER_PARTICLE,
            what=f"resampling {len(particles.masses):,} particles",
            path=getattr(source, "path", None),
        )
    except MemoryLimit as err:
        raise MemoryLimit(f"{err.reason}; {OUT_OF_CORE_HINT}", path=err.path, element=err.element) from None
    plan = plan_deposit(particles, grid, [*fields, *map(vector_request, vectors.values())], settings)
    timings["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    grids, report = yield from staged(resample(plan), "resample")
    timings["resample"] = time.perf_counter() - t
    report.notes = notes + report.notes
    # Placed in the file's numbers: in its length unit where it states one (world_unit), so that
    # the VDB and the scale bar say which.
    placed = {"length_unit": particles.length_unit, "world_scale": particles.metres_per_unit,
              "world_unit": particles.length_unit}  # fmt: skip
    vector_fields = []
    for name, key in vectors.items():
        data = np.stack([grids.pop(c) for c in vector_components(key)], axis=-1)
        vector = VectorVolume(data, grid.index_to_world, field_name=name, units=particles.units.get(key, ""))
        vector_fields.append(vector)
        grids[f"{name}_magnitude"] = vector.magnitude().data
    volumes = [
        Volume(values, grid.index_to_world, field_name=name, units=_units_of(particles, name), **placed)
        for name, values in grids.items()
    ]
    return ParticleResult(volumes, report, grid, notes, timings, particles=particles, vectors=vector_fields)


def _units_of(particles, name: str) -> str:
    if name in particles.units or not name.endswith("_magnitude"):
        return particles.units.get(name, "")
    return particles.units.get(particles.vector_named(name.removesuffix("_magnitude")), "")


def source_record(source: ParticleSource, settings: DepositSettings, grid: ResampleGrid, fields, available=()) -> str:
    """The JSON a particle volume keeps: its source, deposit settings, grid and fields."""
    return json.dumps(
        {
            "path": str(Path(source.path).resolve()),
            "format": source.format_name,
            "columns": source.columns,
            "part_type": source.part_type,
            "smoothing": source.smoothing,
            "neighbours": source.neighbours,
            "kernel": settings.kernel,
            "level_h": None if math.isinf(settings.level_h) else settings.level_h,
            "subsamples": settings.subsamples,
            "box_h": settings.box_h,
            "normalize": settings.normalize,
            "min_weight": settings.min_weight,
            "grid": grid_record(grid),
            "fields": list(fields),
            "available": list(available),
        }
    )


def source_of_record(record: dict) -> tuple[ParticleSource, DepositSettings]:
    """The source and deposit settings a ``source_record`` holds."""
    source = ParticleSource(
        record["path"],
        record["format"],
        record["columns"],
        record["part_type"],
        record["smoothing"],
        record["neighbours"],
    )
    settings = DepositSettings(
        kernel=record["kernel"],
        level_h=record["level_h"] if record["level_h"] is not None else math.inf,
        subsamples=record["subsamples"],
        box_h=record.get("box_h", 0.0),  # a record without box_h deposited with sub-points
        normalize=record["normalize"],
        min_weight=record["min_weight"],
    )
    return source, settings
