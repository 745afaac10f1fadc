"""The FE mesh import pipeline without Blender: read the mesh (meshio, Exodus),
plan the scan conversion of the fields in use onto a grid and run it with the
pass the caller hands in (the GPU scan-conversion pass, or ``scan_convert_cpu``,
the NumPy reference), as a generator of ``(stage, done, total)`` steps that
returns a ``MeshResult``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import defaults
from .errors import VolVizError
from .fe_files import read_fe_mesh
from .memory_budget import FE_BYTES_PER_CELL, FE_BYTES_PER_VOXEL, check_resample_fits
from .scan_convert import plan_scan, scan_convert_cpu
from .sph_grid import ResampleResult, grid_record, make_grid
from .volume import Volume


@dataclass
class MeshResult(ResampleResult):
    mesh: object = None  # the FEMesh as read, for its surface object


def mesh_steps(
    path,
    scan=scan_convert_cpu,
    *,
    fields=None,
    vectors=(),
    resolution=defaults.RESOLUTION,
    voxel_size=None,
    bounds=None,
    format_name=None,
    time_step=None,
    grid=None,
):
    """Yields (stage, done, total); returns a MeshResult (volumes named by field).

    scan : plan -> (grids, active, report): the GPU pass (``gpu_shaders.scan_convert``)
        or ``scan_convert_cpu``.
    fields : the point or cell data to convert (default: the mesh's first, unless ``vectors``).
    vectors : point or cell vectors kept as vectors: their components converted, the volume
        ``NAME_magnitude`` carrying the vector (``Volume.vector``; a Vec3s grid in the VDB).
    grid : the grid to convert onto; else one over ``bounds`` (default: the mesh's
        points' box) at ``resolution`` voxels along its longest side, or of ``voxel_size``.
    """
    timings, notes = {}, []
    t = time.perf_counter()
    yield "read", 0, 3
    mesh = read_fe_mesh(path, format_name=format_name, notes=notes, time_step=time_step)
    timings["read"] = time.perf_counter() - t
    vectors = tuple(dict.fromkeys(vectors))
    for name in vectors:
        if name not in mesh.vector_names():
            known = ", ".join(mesh.vector_names()) or "none"
            raise VolVizError(f"no vector field {name!r} (vectors: {known})", path=path, element="vectors")
    fields = tuple(fields) if fields else (() if vectors else tuple(mesh.field_names()[:1]))
    components = tuple(f"{name}_{c}" for name in vectors for c in "xyz")
    if not fields and not vectors:
        raise VolVizError("the mesh has no point or cell data to convert", path=path, element="fields")
    if grid is None:
        lo, hi = bounds if bounds is not None else (mesh.points.min(axis=0), mesh.points.max(axis=0))
        grid = make_grid(lo, hi, resolution=resolution, voxel_size=voxel_size)
    check_resample_fits(
        grid.shape,
        len(fields) + 4 * len(vectors),
        FE_BYTES_PER_VOXEL,
        mesh.cell_count * FE_BYTES_PER_CELL,
        what=f"scan-converting {mesh.cell_count:,} cells",
        path=path,
    )
    t = time.perf_counter()
    yield "plan", 1, 3
    plan = plan_scan(mesh, grid, tuple(dict.fromkeys(fields + components)))
    timings["plan"] = time.perf_counter() - t
    t = time.perf_counter()
    yield "scan", 2, 3
    grids, active, report = scan(plan)
    timings["scan"] = time.perf_counter() - t
    report.notes = notes + report.notes
    placed = {"active": active, "zeros_inside": True}
    volumes = [
        Volume(values, grid.index_to_world, field_name=name, **placed)
        for name, values in grids.items()
        if name in fields
    ]
    for name in vectors:
        vector = np.stack([grids[f"{name}_{c}"] for c in "xyz"], axis=-1)
        magnitude = np.linalg.norm(vector.astype(np.float64), axis=-1).astype(np.float32)
        volumes.append(Volume(magnitude, grid.index_to_world, field_name=f"{name}_magnitude", vector=vector,
                              vector_name=name, **placed))  # fmt: skip
    return MeshResult(volumes, report, grid, notes, timings, mesh=mesh)


def source_record(path, result: MeshResult) -> str:
    """The JSON a mesh volume keeps: its source, grid and fields."""
    return json.dumps(
        {
            "path": str(Path(path).resolve()),
            "grid": grid_record(result.grid),
            "fields": [v.field_name for v in result.volumes],
            "available": result.mesh.field_names(),
        }
    )
