"""SPH snapshots larger than memory to one OpenVDB file: ``core.sph_out_of_core``'s tiles
written into OpenVDB grids as they come (``TiledVDB``: a tree holds only the voxels set, so
the result is as sparse as the particles' supports), then saved atomically.

The file holds what the in-memory import writes (``vdb_write.write_vdb``): a float grid a
field, a Vec3s grid a vector beside its ``NAME_magnitude``, each with its ring of face
copies (made here from the tiles at the grid's faces), the data's box, units and length
unit in the metadata.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.errors import OptionError, VolVizError
from ...core.particle_pipeline import ParticleSource
from ...core.particle_readers import particle_format_for
from ...core.particle_readers.hdf5_chunks import HDF5Rows
from ...core.progress import run_steps, run_with_progress
from ...core.sph_deposit import DepositSettings, vector_components
from ...core.sph_out_of_core import OutOfCoreResult, out_of_core_steps, tile_steps
from .dask_bake import open_client
from .resample_passes import sph_pass
from .vdb_format import (
    DATA_MAX_METADATA,
    DATA_MIN_METADATA,
    LENGTH_UNIT_METADATA,
    METRES_PER_UNIT_METADATA,
    openvdb_module,
)
from .vdb_write import _place, _write_atomically, vdb_output_path


class TiledVDB:
    """A sink for ``out_of_core_steps``: each tile copied into its grids, with the ring of
    face copies where the tile meets the grid's faces (``vdb_write._ringed_grid``'s ring)."""

    def __init__(self, grid, fields, vectors: dict):
        self.vdb = openvdb_module()
        self.shape = tuple(int(n) for n in grid.shape)
        self.fields = tuple(fields)
        self.vectors = dict(vectors)  # asked -> the file's name
        self.grids = {name: self.vdb.FloatGrid() for name in self.fields}
        for name in self.vectors:
            self.grids[name] = self.vdb.Vec3SGrid()
            self.grids[f"{name}_magnitude"] = self.vdb.FloatGrid()

    def __call__(self, first, tile: dict) -> None:
        first = np.asarray(first, dtype=np.int64)
        some = next(iter(tile.values()))
        last = first + np.asarray(some.shape)
        ring = [(int(a == 0), int(b == n)) for a, b, n in zip(first, last, self.shape, strict=True)]
        ijk = tuple(int(a) - r[0] for a, r in zip(first, ring, strict=True))
        for name in self.fields:
            self.grids[name].copyFromArray(np.pad(np.asarray(tile[name], np.float32), ring, mode="edge"), ijk=ijk)
        for name, key in self.vectors.items():
            vector = np.stack([tile[c] for c in vector_components(key)], axis=-1).astype(np.float32)
            padded = np.pad(vector, [*ring, (0, 0)], mode="edge")
            self.grids[name].copyFromArray(padded, ijk=ijk)
            self.grids[f"{name}_magnitude"].copyFromArray(np.linalg.norm(padded, axis=-1).astype(np.float32), ijk=ijk)

    def write(self, path, index_to_world, units: dict, length_unit: str = "", metres_per_unit: float = 1.0) -> Path:
        """The grids, placed and described, to ``path`` atomically (vectors first, as
        ``write_vector_vdb`` orders them)."""
        path = Path(path)
        order = [*self.vectors, *self.fields, *(f"{n}_magnitude" for n in self.vectors)]
        grids = []
        smallest = float(np.min(np.linalg.norm(np.asarray(index_to_world)[:3, :3], axis=0)))
        for name in order:
            grid = self.grids[name]
            grid.name = name
            _place(self.vdb, grid, np.asarray(index_to_world), path, name, smallest)
            grid[DATA_MIN_METADATA] = (0, 0, 0)
            grid[DATA_MAX_METADATA] = tuple(n - 1 for n in self.shape)
            if units.get(name):
                grid["units"] = units[name]
            if length_unit and not isinstance(grid, self.vdb.Vec3SGrid):
                grid[LENGTH_UNIT_METADATA] = str(length_unit)
                grid[METRES_PER_UNIT_METADATA] = float(metres_per_unit)
            grids.append(grid)
        return _write_atomically(self.vdb, path, grids)


def resample_out_of_core(
    source: ParticleSource,
    budget: int,
    vdb_path=None,
    *,
    backend: str = defaults.BACKEND,
    fields=("density",),
    vectors=(),
    settings: DepositSettings | None = None,
    resolution=None,
    voxel_size=None,
    bounds=None,
    show_progress: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
) -> tuple[OutOfCoreResult, Path]:
    """Resample a snapshot larger than memory within ``budget`` bytes into ``vdb_path``
    (default: beside it); (the result, the VDB written). Only HDF5 snapshots are read in
    slices; smoothing lengths (and densities, for fields other than density) must be in it.

    workers / scheduler : deposit the tiles on a local Dask cluster of ``workers`` processes
    or on the cluster of ``scheduler`` (its workers must read this machine's scratch folder);
    each worker holds a tile within the budget, as this process does."""
    with _tile_runner(backend, workers, scheduler) as run_tiles:
        steps = out_of_core_import_steps(
            source, budget, vdb_path, backend=backend, fields=fields, vectors=vectors, settings=settings,
            resolution=resolution, voxel_size=voxel_size, bounds=bounds, run_tiles=run_tiles,
        )  # fmt: skip
        return run_with_progress(steps, "resample-sph", show=show_progress, by_stage=True)


def out_of_core_import_steps(source: ParticleSource, budget: int, vdb_path=None, *, backend=defaults.BACKEND,
                             run_tiles=None, **options):  # fmt: skip
    """``resample_out_of_core`` as steps (stage, done, total), for the import operator's timer
    (Esc closes it: the file and the scratch files are closed and removed); returns (the
    result, the VDB written). ``options``: ``out_of_core_steps``' fields, vectors, settings,
    resolution, voxel_size, bounds."""
    path = Path(source.path)
    if particle_format_for(path, source.format_name).name != "hdf5":
        raise VolVizError(
            "only HDF5 snapshots are read out of core (--memory-budget); resample other formats in memory",
            path=path,
            element="memory budget",
        )
    vdb_path = vdb_output_path(path, vdb_path)
    fields, vectors = options.get("fields", ("density",)), options.get("vectors", ())
    with HDF5Rows(path, columns=source.columns, part_type=source.part_type, fields=fields, vectors=vectors) as rows:
        result = yield from out_of_core_steps(
            rows, sph_pass(backend), TiledVDB, budget=budget, run_tiles=run_tiles, widest=_widest(backend), **options
        )
        probe = rows.read(0, 1)
    units = {name: probe.units.get(name, "") for name in result.fields}
    units.update({name: probe.units.get(key, "") for name, key in result.vectors.items()})
    units.update({f"{name}_magnitude": units[name] for name in result.vectors})
    result.sink.write(vdb_path, result.grid.index_to_world, units, probe.length_unit, probe.metres_per_unit)
    return result, vdb_path


def _widest(backend: str) -> int | None:
    """The GPU's largest 3D texture side, which a padded tile must fit (None on the CPU)."""
    if backend != "gpu":
        return None
    from ...gpu_shaders.gpu_context import init_gpu
    from ...gpu_shaders.volume_fit import texture_limit

    init_gpu()
    return texture_limit()


def link_out_of_core(result: OutOfCoreResult, vdb_path, collection, name: str, source_path, log_scale: bool = False):
    """A Volume object showing the first field of an out-of-core VDB (read as the preview
    draws it: a cloud too big for its dense box as its bricks), the default TF."""
    from .import_grid import object_with_default_tf, read_volumes

    shown = next(v for v in read_volumes(vdb_path, sparse=True) if v.field_name == result.fields[0])
    return object_with_default_tf(collection, vdb_path, shown, name, source=source_path, log_scale=log_scale)


@contextmanager
def _tile_runner(backend: str, workers: int | None, scheduler: str | None):
    """None (the tiles deposited here) or a runner over a Dask cluster, closed after."""
    if workers is None and scheduler is None:
        yield None
        return
    if backend != "cpu":
        # gpu.init in a Dask worker's task thread gets no EGL surface (EGL_BAD_MATCH) and the
        # first dispatch kills the worker: the tiles run the CPU pass there.
        raise OptionError(
            "the GPU pass does not start in a Dask worker's thread: spread the tiles with --backend cpu, or deposit "
            "them here on the GPU (without --workers / --scheduler)",
            element="--workers" if workers is not None else "--scheduler",
        )
    client, cluster = open_client(scheduler, workers)
    try:
        yield dask_tiles(client, backend)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def dask_tiles(client, backend: str):
    """``out_of_core_steps``' run_tiles on a Dask client: a task a tile (``tile_task``), the
    outputs taken as they finish (a task lost with its worker runs again elsewhere)."""
    import distributed

    def run(jobs, _resample):
        futures = {
            client.submit(
                tile_task, job, backend, key=f"volviz-tile-{i}-{Path(job.path).name}", pure=False, retries=2
            ): job
            for i, job in enumerate(jobs)
        }
        done = 0
        for future in distributed.as_completed(futures):
            output = future.result()
            done += futures[future].rows
            yield done
            yield output

    return run


def tile_task(job, backend: str):
    """One tile on a worker: its pass started there."""
    return run_steps(tile_steps(job, sph_pass(backend)))
