"""SPH snapshots larger than memory: read in slices, binned into tiles on disk, deposited a
tile at a time within a stated memory budget.

The in-memory path (``particle_pipeline.particle_steps``) holds every particle, its plan
(about 100 bytes a particle) and the whole grid at once: 10^8 particles need some 14 GB.
Here the work is cut so that none of it holds more than the budget allows:

1. **scan**: the file is read a slice of rows at a time (``HDF5Rows``: h5py reads through
   the dataset's own chunks) for the grid's bounds (every support), the largest smoothing
   length (the coarsest deposit level, hence the tiles' apron) and the total mass.
2. **tiles**: the grid is cut into cubes of ``tile`` voxels, each deposited with an apron
   of ``pad`` voxels (the coarsest level's cell, ``pad`` = 2^L, and ``tile`` a multiple of
   it: a tile's coarse levels are then cells of the whole grid's, its apron holds the
   coarse cells the trilinear prolongation reads beyond it, and at the grid's faces its
   clamp is the whole grid's). The tile is the largest whose working set (a float64 sum and
   the pass's images a voxel and quantity) leaves room for the particles.
3. **bin**: each slice's particles are appended to the scratch file of every tile whose
   padded box their support reaches (float64 rows: a particle near a face is in two).
4. **deposit**: each tile's particles are read back a budgeted chunk at a time, planned on
   the tile's sub-grid (``plan_deposit``, so every particle deposits as in memory), run
   through the pass handed in (GPU or CPU), summed, finished with the whole grid's mass
   floor, cut to the tile's own voxels and handed to ``sink(first_voxel, grids)``.

Every voxel of a tile receives every particle whose support reaches it, deposited by the
same plan: the field equals the in-memory one up to the order of the sums (float64 on the
CPU, float32 on the GPU, whose per-level scales also follow the tile's particles). What is
refused, before anything is allocated: a budget smaller than the smallest tile and a
particle chunk, and a result (the sink's sparse grid, at most every voxel the particles'
supports reach) past what the budget leaves. The scratch files sit under the user's cache
folder and are removed at the end, also when the work is cancelled.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, replace
from functools import partial
from itertools import product
from pathlib import Path

import numpy as np

from .errors import MemoryLimit, VolVizError
from .memory_budget import SPH_BYTES_PER_PARTICLE, SPH_BYTES_PER_VOXEL
from .particles import DENSITY_FIELD, Particles
from .playback_cache import volviz_cache_folder
from .sph_deposit import (
    DepositSettings,
    ResampleReport,
    finish_quantities,
    mass_floor,
    plan_deposit,
    quantity_columns,
    touching_grid,
    vector_request,
)
from .sph_grid import ResampleGrid, make_grid
from .sph_kernels import SUPPORT

ACCUMULATOR_BYTES = 8  # a tile's float64 sum, a voxel and quantity
RESULT_BYTES = 4  # a float32 output voxel (the sink's grid holds the voxels the supports reach)
MIN_TILE = 32  # voxels a side: smaller tiles spend more on aprons and passes than they save
MIN_CHUNK = 10_000  # particles
SCAN_SHARE = 0.25  # of the budget, for the slices read while scanning and binning


def parse_budget(text) -> int:
    """'4G', '512M', '2.5GiB' or a number of bytes -> bytes."""
    value = str(text).strip().upper().removesuffix("IB").removesuffix("B")
    scale = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(value[-1:], 1)
    try:
        number = float(value[:-1] if scale > 1 else value)
    except ValueError:
        raise VolVizError(f"not a memory size: {text!r} (e.g. 4G, 512M)", element="memory budget") from None
    if not (number > 0 and math.isfinite(number)):
        raise VolVizError(f"the memory budget must be > 0, got {text!r}", element="memory budget")
    return int(number * scale)


@dataclass(frozen=True)
class Tiling:
    """The grid cut into cubes of ``tile`` voxels, each deposited with ``pad`` voxels around it."""

    grid: ResampleGrid
    tile: int
    pad: int

    @property
    def counts(self) -> tuple[int, int, int]:
        return tuple(-(-int(n) // self.tile) for n in self.grid.shape)

    def own(self, index) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): the voxels tile ``index`` holds, [lo, hi) along each axis."""
        lo = np.asarray(index, dtype=np.int64) * self.tile
        return lo, np.minimum(lo + self.tile, self.grid.shape)

    def padded(self, index) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi): the voxels it is deposited on, clipped to the grid."""
        lo, hi = self.own(index)
        return np.maximum(lo - self.pad, 0), np.minimum(hi + self.pad, self.grid.shape)

    def working_bytes(self, quantities: int) -> int:
        """What depositing one tile holds a voxel and quantity: the float64 sum and the pass's."""
        voxels = int(np.prod([min(int(n), self.tile) + 2 * self.pad for n in self.grid.shape]))
        return quantities * (ACCUMULATOR_BYTES + SPH_BYTES_PER_VOXEL) * voxels

    def sub_grid(self, lo, hi) -> ResampleGrid:
        """The grid of voxels [lo, hi) of the whole grid (its levels are cells of the whole's
        where lo is a multiple of their ratio)."""
        origin = tuple(o + int(i) * s for o, i, s in zip(self.grid.origin, lo, self.grid.spacing, strict=True))
        return ResampleGrid(origin, self.grid.spacing, tuple(int(b - a) for a, b in zip(lo, hi, strict=True)))


@dataclass
class Scan:
    count: int
    lo: np.ndarray
    hi: np.ndarray
    max_h: float
    total_mass: float
    columns: tuple  # ((name, width), ...) of the scratch rows
    cell_lo: np.ndarray | None = None  # (cells, 3): the supports' box of each SWIFT cell's particles
    cell_hi: np.ndarray | None = None


@dataclass
class OutOfCoreResult:
    grid: ResampleGrid
    fields: tuple  # the scalar grids the sink received
    vectors: dict  # vector asked -> the file's name: the sink received its NAME_x, NAME_y, NAME_z
    report: ResampleReport
    tiling: Tiling
    notes: list
    timings: dict
    planned_bytes: int  # what the budget was planned for: the result, a tile, a chunk of particles
    sink: object = None


def coarsest_pad(max_h: float, grid: ResampleGrid, settings: DepositSettings) -> int:
    """2^L of the coarsest level a particle of smoothing length ``max_h`` deposits on."""
    if math.isinf(settings.level_h) or max_h <= 0:
        return 1
    level = np.frexp(max_h / (max(grid.spacing) * settings.level_h))[1] - 1
    return 2 ** int(np.clip(level, 0, settings.max_level))


def choose_tiling(
    grid: ResampleGrid, pad: int, quantities: int, particle_bytes: int, budget: int, widest: int | None = None
) -> tuple[Tiling, int]:
    """(tiling, particles a chunk): the largest tile (a multiple of ``pad`` and of MIN_TILE's
    power of two) whose working set takes at most half the budget and whose padded side is at
    most ``widest`` voxels (the GPU's largest 3D texture), the rest for a chunk of particles.
    Refused where even the smallest tile and MIN_CHUNK particles do not fit."""
    step = max(pad, 8)
    largest = -(-max(int(n) for n in grid.shape) // step) * step
    smallest = max(step, -(-MIN_TILE // step) * step)

    def working(t):
        return Tiling(grid, t, pad).working_bytes(quantities)

    def narrow(t):
        return widest is None or min(max(int(n) for n in grid.shape), t + 2 * pad) <= widest

    if not narrow(smallest):
        raise VolVizError(
            f"no tile of {smallest}^3 voxels and its {pad}-voxel apron fits the GPU's largest 3D texture ({widest} "
            "a side): resample at a coarser resolution, or on the CPU (--backend cpu)",
            element="grid",
        )
    fitting = [t for t in range(smallest, max(smallest, largest) + 1, step) if working(t) <= budget // 2 and narrow(t)]
    tile = fitting[-1] if fitting else smallest
    chunk = (budget - working(tile)) // max(1, particle_bytes)
    if working(smallest) + MIN_CHUNK * particle_bytes > budget:
        raise MemoryLimit(
            f"a budget of {budget / 2**20:.1f} MiB holds no tile of {smallest}^3 voxels with a {pad}-voxel apron "
            f"({working(smallest) / 2**20:.1f} MiB) and {MIN_CHUNK:,} particles "
            f"({MIN_CHUNK * particle_bytes / 2**20:.1f} MiB): give a larger --memory-budget",
            element="memory budget",
        )
    return Tiling(grid, int(tile), int(pad)), int(max(MIN_CHUNK, chunk))


def _columns_of(particles: Particles) -> tuple:
    columns = [("positions", 3), ("masses", 1), ("smoothing_lengths", 1)]
    if particles.densities is not None:
        columns.append(("densities", 1))
    columns += [(f"field:{name}", 1 if v.ndim == 1 else 3) for name, v in particles.fields.items()]
    return tuple(columns)


def _rows_of(particles: Particles, columns) -> np.ndarray:
    parts = []
    for name, _width in columns:
        values = particles.fields[name[6:]] if name.startswith("field:") else getattr(particles, name)
        parts.append(np.asarray(values, dtype=np.float64).reshape(particles.count, -1))
    return np.concatenate(parts, axis=1)


def _particles_of(rows: np.ndarray, columns, like: Particles) -> Particles:
    values, at = {}, 0
    for name, width in columns:
        block = rows[:, at : at + width]
        values[name] = block[:, 0] if width == 1 and name != "positions" else block
        at += width
    fields = {name[6:]: v for name, v in values.items() if name.startswith("field:")}
    return Particles(
        values["positions"], values["masses"], values["smoothing_lengths"], values.get("densities"), fields,
        like.units, like.path, like.length_unit, like.metres_per_unit,
    )  # fmt: skip


def scan_rows(rows, chunk: int):
    """Steps ("scan", done, count) over the file; returns its Scan."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    max_h, total_mass, columns = 0.0, 0.0, None
    cells = getattr(rows, "cells", None)
    cell_lo = cell_hi = None
    if cells is not None:
        cell_lo, cell_hi = np.full((len(cells), 3), np.inf), np.full((len(cells), 3), -np.inf)
    for start in range(0, rows.count, chunk):
        stop = min(rows.count, start + chunk)
        particles = rows.read(start, stop)
        if particles.smoothing_lengths is None:
            raise VolVizError(
                "has no smoothing lengths: out of core, they are read, not estimated (estimate them in memory, or "
                "resample without --memory-budget)",
                path=rows.path,
                element="smoothing length",
            )
        columns = columns or _columns_of(particles)
        reach = SUPPORT * particles.smoothing_lengths[:, None]
        lo = np.minimum(lo, (particles.positions - reach).min(axis=0))
        hi = np.maximum(hi, (particles.positions + reach).max(axis=0))
        max_h = max(max_h, float(particles.smoothing_lengths.max()))
        total_mass += float(particles.masses.sum())
        if cells is not None:
            _cell_bounds(cells, start, particles.positions - reach, particles.positions + reach, cell_lo, cell_hi)
        yield "scan", stop, rows.count
    return Scan(rows.count, lo, hi, max_h, total_mass, columns, cell_lo, cell_hi)


def _cell_bounds(cells: np.ndarray, start: int, low: np.ndarray, high: np.ndarray, cell_lo, cell_hi) -> None:
    """Widen each cell's supports' box by the rows [start, start + len(low)) it holds."""
    stop = start + len(low)
    first = int(np.searchsorted(cells[:, 1], start, side="right"))
    last = int(np.searchsorted(cells[:, 0], stop, side="left"))
    runs = np.clip(cells[first:last, 0], start, stop) - start  # where each cell's rows begin in the chunk
    np.minimum(cell_lo[first:last], np.minimum.reduceat(low, runs, axis=0), out=cell_lo[first:last])
    np.maximum(cell_hi[first:last], np.maximum.reduceat(high, runs, axis=0), out=cell_hi[first:last])


def _tile_ranges(centre: np.ndarray, reach: np.ndarray, tiling: Tiling):
    """Per axis (first, last) tile whose padded box each particle's support reaches (a voxel
    generous: the plan drops what does not touch)."""
    counts = tiling.counts
    first, last = [], []
    for axis in range(3):
        a = np.floor((centre[:, axis] - reach[:, axis] - tiling.pad - 1.0) / tiling.tile)
        b = np.floor((centre[:, axis] + reach[:, axis] + tiling.pad + 1.0) / tiling.tile)
        first.append(np.clip(a, 0, counts[axis]).astype(np.int64))  # counts: past the grid, no tile
        last.append(np.clip(b, -1, counts[axis] - 1).astype(np.int64))
    return first, last


def bin_rows(rows, scan: Scan, tiling: Tiling, chunk: int, folder: Path):
    """Steps ("bin", done, count); returns {tile index: rows written}: every particle appended
    (as float64 rows of scan.columns) to the scratch file of each tile it may reach."""
    grid = tiling.grid
    spacing = np.asarray(grid.spacing)
    counts = np.asarray(tiling.counts)
    written: dict = {}
    for start in range(0, rows.count, chunk):
        stop = min(rows.count, start + chunk)
        particles = rows.read(start, stop)
        centre = grid.to_index(particles.positions)
        reach = SUPPORT * particles.smoothing_lengths[:, None] / spacing + 0.5
        first, last = _tile_ranges(centre, reach, tiling)
        table = _rows_of(particles, scan.columns)
        spans = [int((b - a).max(initial=0)) + 1 for a, b in zip(first, last, strict=True)]
        for offset in product(*(range(s) for s in spans)):
            idx = [a + o for a, o in zip(first, offset, strict=True)]
            keep = np.ones(len(table), dtype=bool)
            for axis in range(3):
                keep &= idx[axis] <= last[axis]
            if not keep.any():
                continue
            flat = np.ravel_multi_index(tuple(i[keep] for i in idx), counts)
            order = np.argsort(flat, kind="stable")
            flat, chosen = flat[order], np.flatnonzero(keep)[order]
            tiles, starts = np.unique(flat, return_index=True)
            for tile, a, b in zip(tiles, starts, [*starts[1:], len(flat)], strict=True):
                with open(folder / f"{int(tile)}.rows", "ab") as handle:
                    table[chosen[a:b]].tofile(handle)
                written[int(tile)] = written.get(int(tile), 0) + int(b - a)
        yield "bin", stop, rows.count
    return written


def _spilled_rows(path, width: int):
    """(start, count) -> float64 rows of a tile's scratch file."""

    def read(start: int, count: int) -> np.ndarray:
        table = np.fromfile(path, dtype=np.float64, count=count * width, offset=start * width * 8)
        return table.reshape(count, width)

    return read


def _file_rows(rows, columns):
    """(start, count) -> float64 rows read from the file itself (a grid of one tile: no scratch)."""

    def read(start: int, count: int) -> np.ndarray:
        return _rows_of(rows.read(start, start + count), columns)

    return read


def _range_rows(rows, ranges, columns):
    """(start, count) -> float64 rows of the concatenated row ``ranges`` of the file."""

    def read(start: int, count: int) -> np.ndarray:
        return _rows_of(rows.read_ranges(ranges, start, start + count), columns)

    return read


def _chunked_deposit(read_table, n: int, chunk: int, make_plan, resample, accumulate):
    """Steps (rows of the tile done) over a tile's rows a chunk at a time (``read_table(start,
    count)``): each planned, run through the pass and added up."""
    for start in range(0, n, chunk):
        count = min(chunk, n - start)
        plan = make_plan(read_table(start, count))
        if plan.levels:
            steps = resample(plan)
            while True:
                try:
                    done, total = next(steps)
                except StopIteration as finished:
                    accumulate(plan, *finished.value)
                    break
                yield start + count * done // max(1, total)
        yield start + count


def out_of_core_steps(
    rows,
    resample,
    sink_for,
    *,
    fields=(DENSITY_FIELD,),
    vectors=(),
    settings: DepositSettings | None = None,
    budget: int,
    resolution: int | None = None,
    voxel_size=None,
    bounds=None,
    grid: ResampleGrid | None = None,
    scratch: Path | None = None,
    run_tiles=None,
    widest: int | None = None,
):
    """Yields (stage, done, total); returns an OutOfCoreResult (the grids went to ``sink``).

    rows : an ``HDF5Rows`` (count, row_bytes, read(start, stop) -> Particles, path)
    resample : the pass, plan -> steps returning (grids, report) (``sph_pass``)
    sink_for : (grid, fields, vectors) -> sink, called once the grid is known (vectors: asked
        -> the file's name); sink(first voxel (3,) int, {name: (nx, ny, nz) float32}) takes a
        tile at a time, a vector as its components (``vector_components`` of the file's name).
        The sink is the result's ``sink``.
    budget : bytes this work may hold at once (the slices, a tile, its particles, the result)
    run_tiles : (jobs, resample) -> a generator of rows done and TileOutputs: where the tiles
        are deposited (default ``local_tiles``, here one after another; a Dask cluster's)
    scratch : the folder for the tiles' scratch files (they must be readable where the tiles run)
    widest : the most voxels a padded tile may span (the GPU pass's largest 3D texture), or None
    """
    settings = settings or DepositSettings()
    timings, notes = {}, []
    t = time.perf_counter()
    scan_chunk = max(MIN_CHUNK, int(budget * SCAN_SHARE) // (4 * rows.row_bytes))
    scan = yield from scan_rows(rows, scan_chunk)
    timings["scan"] = time.perf_counter() - t
    requested = [*fields, *(vector_request(v) for v in vectors)]
    probe = rows.read(0, 1)
    names, _ = quantity_columns(probe, requested, settings.normalize)
    vectors = {v: probe.vector_named(v) for v in vectors}
    requested = [*fields, *(vector_request(k) for k in vectors.values())]
    if grid is None:
        lo, hi = bounds if bounds is not None else (scan.lo, scan.hi)
        grid = make_grid(lo, hi, resolution=resolution, voxel_size=voxel_size, dense=False)
    sink = sink_for(grid, tuple(fields), dict(vectors))
    width = sum(w for _, w in scan.columns)
    particle_bytes = 2 * 8 * width + SPH_BYTES_PER_PARTICLE + 16 * len(names)
    outputs = len(fields) + 4 * len(vectors)  # a vector: its three components and its magnitude
    # The result a sink holds: at most every voxel the supports reach. The tiles are planned
    # in what the whole grid's result leaves of the budget where that holds a tile, else in
    # the budget (the result checked on the tiles the particles reach, once binned).
    pad = coarsest_pad(scan.max_h, grid, settings)
    whole = int(np.prod(grid.shape)) * outputs * RESULT_BYTES
    try:
        tiling, chunk = choose_tiling(grid, pad, len(names), particle_bytes, budget - whole, widest)
    except MemoryLimit:
        tiling, chunk = choose_tiling(grid, pad, len(names), particle_bytes, budget, widest)
    scratch = Path(scratch) if scratch is not None else volviz_cache_folder("out_of_core")
    scratch.mkdir(parents=True, exist_ok=True)
    folder = Path(tempfile.mkdtemp(prefix=f"sph-{os.getpid()}-", dir=scratch))
    # One tile holds the grid (the usual case for grids that fit and particles that do not):
    # deposited straight from the file, a chunk at a time, with no scratch files to write and
    # read back. Spread over workers, the tiles always go through scratch files.
    direct = int(np.prod(tiling.counts)) == 1 and run_tiles is None
    # A SWIFT snapshot's cells (its particles sorted by cell): each tile reads the cells whose
    # particles' supports reach it, straight from the file, no scratch files either.
    by_cells = not direct and run_tiles is None and scan.cell_lo is not None
    ranges = {}
    try:
        t = time.perf_counter()
        if direct:
            written = {0: scan.count}
            run_tiles = partial(local_tiles, read_table=_file_rows(rows, scan.columns))
        elif by_cells:
            ranges = _cell_tiles(rows.cells, scan, tiling)
            written = {tile: sum(b - a for a, b in spans) for tile, spans in ranges.items()}
            run_tiles = partial(local_tiles, rows=rows)
        else:
            written = yield from bin_rows(rows, scan, tiling, scan_chunk, folder)
        run_tiles = run_tiles or local_tiles
        timings["bin"] = time.perf_counter() - t
        tile_voxels = sum(int(np.prod(np.subtract(*tiling.own(np.unravel_index(i, tiling.counts))[::-1])))
                          for i in written)  # fmt: skip
        result_bytes = tile_voxels * outputs * RESULT_BYTES
        working = budget - result_bytes
        tile_bytes = tiling.working_bytes(len(names))
        if working < tile_bytes + MIN_CHUNK * particle_bytes:
            raise MemoryLimit(
                f"the result ({outputs} grid(s) over the {tile_voxels:,} voxels the particles reach, "
                f"{result_bytes / 2**30:.2f} GiB) and a tile ({tile_bytes / 2**30:.2f} GiB) need more than the "
                f"budget of {budget / 2**30:.2f} GiB",
                path=rows.path,
                element="memory budget",
            )
        chunk = max(MIN_CHUNK, min(chunk, (working - tile_bytes) // particle_bytes))
        t = time.perf_counter()
        jobs = _tile_jobs(probe, scan, tiling, written, None if direct or by_cells else folder, chunk, requested,
                          settings, ranges)  # fmt: skip
        report = yield from _deposit_tiles(rows, scan, tiling, jobs, run_tiles, resample, sink, requested)
        timings["deposit"] = time.perf_counter() - t
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    spilled = sum(written.values())
    if by_cells:
        notes.append(
            f"out of core: {len(written)} of {int(np.prod(tiling.counts))} tiles of {tiling.tile}^3 voxels (apron "
            f"{tiling.pad}) read from the snapshot's {len(rows.cells):,} cells, {spilled:,} rows for "
            f"{scan.count:,} particles ({spilled / max(1, scan.count):.3f} per particle); no scratch files"
        )
    elif direct:
        notes.append(f"out of core: one tile of {tiling.tile}^3 voxels, deposited from the file in chunks of "
                     f"{chunk:,} particles")  # fmt: skip
    else:
        notes.append(
            f"out of core: {len(written)} of {int(np.prod(tiling.counts))} tiles of {tiling.tile}^3 voxels (apron "
            f"{tiling.pad}) hold particles; {spilled:,} rows binned for {scan.count:,} particles "
            f"({spilled / max(1, scan.count):.3f} per particle); chunks of {chunk:,} particles"
        )
    if getattr(rows, "cell_note", ""):
        notes.append(rows.cell_note)
    report.notes = notes + report.notes
    planned = result_bytes + tile_bytes + chunk * particle_bytes
    return OutOfCoreResult(grid, tuple(fields), vectors, report, tiling, notes, timings, planned, sink)


class _TileSum:
    """One tile's quantities summed over its chunks of particles (float64), and their counts."""

    def __init__(self, shape):
        self.shape, self.acc, self.names = tuple(shape), None, None
        self.point_masses, self.per_level = 0, {}

    def add(self, plan, grids: dict, report) -> None:
        if self.acc is None:
            self.names = plan.quantity_names
            self.acc = np.zeros((len(self.names), *self.shape))
        for q, name in enumerate(self.names):
            self.acc[q] += grids[name]
        self.point_masses += report.point_masses
        for level, n in report.per_level.items():
            self.per_level[level] = self.per_level.get(level, 0) + n


@dataclass(frozen=True)
class TileJob:
    """One tile's deposit, all it needs (a Dask worker gets it whole): its scratch rows, where
    they go, how they deposit and finish."""

    path: str | None  # the tile's scratch file (None: the rows come from the file itself)
    rows: int
    columns: tuple
    like: Particles  # a particle of the file: its units, path and length unit
    grid: ResampleGrid  # the padded tile's grid
    cut: tuple  # the tile's own voxels within it (slices)
    first: tuple  # the tile's first voxel in the whole grid
    fields: tuple  # the requested fields (vector requests included)
    settings: DepositSettings
    floor: float  # the whole grid's mass floor
    chunk: int
    ranges: tuple = ()  # the file's row ranges it reads (SWIFT cells), where not a scratch file


@dataclass
class TileOutput:
    first: tuple
    grids: dict  # name -> the tile's own voxels, float32 (empty where no particle reached it)
    point_masses: int
    per_level: dict


def tile_steps(job: TileJob, resample, read_table=None):
    """Steps (rows of the tile done); returns its TileOutput. The rows come from its scratch
    file (removed after), or from ``read_table(start, count)``."""
    width = sum(w for _, w in job.columns)
    make_plan = partial(_tile_plan, columns=job.columns, like=job.like, grid=job.grid, fields=job.fields,
                        settings=job.settings)  # fmt: skip
    tile_sum = _TileSum(job.grid.shape)
    read_table = read_table or _spilled_rows(job.path, width)
    yield from _chunked_deposit(read_table, job.rows, job.chunk, make_plan, resample, tile_sum.add)
    if job.path is not None:
        Path(job.path).unlink(missing_ok=True)
    grids = {}
    if tile_sum.acc is not None:
        finished = finish_quantities(tile_sum.names, tile_sum.acc, job.settings, job.floor)
        grids = {name: np.ascontiguousarray(values[job.cut]) for name, values in finished.items()}
    return TileOutput(job.first, grids, tile_sum.point_masses, tile_sum.per_level)


def local_tiles(jobs, resample, read_table=None, rows=None):
    """The tiles deposited here, one after another: yields rows done (over all jobs) and each
    TileOutput as it is made (the protocol of ``out_of_core_steps``' ``run_tiles``). A job's
    rows come from ``read_table``, else from its row ranges of ``rows`` (the open file), else
    from its scratch file."""
    done = 0
    for job in jobs:
        table = read_table
        if table is None and job.ranges:
            table = _range_rows(rows, job.ranges, job.columns)
        steps = tile_steps(job, resample, table)
        while True:
            try:
                step = next(steps)
            except StopIteration as finished:
                output = finished.value
                break
            yield done + step
        done += job.rows
        yield output


def _tile_plan(table, *, columns, like, grid, fields, settings):
    return replace(plan_deposit(_particles_of(table, columns, like), grid, fields, settings), raw=True)


def _cell_tiles(cells: np.ndarray, scan: Scan, tiling: Tiling) -> dict:
    """{tile: its row ranges}: the cells whose particles' supports (from the scan) reach the
    tile's padded box (a voxel generous), adjacent cells' runs merged."""
    grid = tiling.grid
    origin, spacing = np.asarray(grid.origin), np.asarray(grid.spacing)
    out = {}
    for tile in range(int(np.prod(tiling.counts))):
        lo, hi = tiling.padded(np.unravel_index(tile, tiling.counts))
        box_lo = origin + (lo - 1.5) * spacing
        box_hi = origin + (hi + 0.5) * spacing
        reach = np.all((scan.cell_hi > box_lo) & (scan.cell_lo < box_hi), axis=1)
        chosen = cells[reach]
        if not len(chosen):
            continue
        breaks = np.flatnonzero(chosen[1:, 0] != chosen[:-1, 1]) + 1
        starts = chosen[np.r_[0, breaks], 0]
        stops = chosen[np.r_[breaks - 1, len(chosen) - 1], 1]
        out[tile] = tuple((int(a), int(b)) for a, b in zip(starts, stops, strict=True))
    return out


def _tile_jobs(probe, scan, tiling, written, folder, chunk, requested, settings, ranges=None) -> list:
    floor = mass_floor(settings, scan.total_mass, tiling.grid)
    jobs = []
    for tile in sorted(written):
        index = np.unravel_index(tile, tiling.counts)
        lo, hi = tiling.padded(index)
        own_lo, own_hi = tiling.own(index)
        cut = tuple(slice(int(a - p), int(b - p)) for a, b, p in zip(own_lo, own_hi, lo, strict=True))
        path = None if folder is None else str(folder / f"{tile}.rows")
        first = tuple(int(v) for v in own_lo)
        job = TileJob(path, written[tile], scan.columns, probe, tiling.sub_grid(lo, hi), cut, first,
                      tuple(requested), settings, floor, chunk, (ranges or {}).get(tile, ()))  # fmt: skip
        jobs.append(job)
    return jobs


def _deposit_tiles(rows, scan, tiling, jobs, run_tiles, resample, sink, requested):
    """Steps ("deposit", rows done, rows binned) over the tiles; returns the ResampleReport."""
    grid = tiling.grid
    total = sum(job.rows for job in jobs)
    point_masses, mass_on_grid, per_level = 0, 0.0, {}
    for item in run_tiles(jobs, resample):
        if not isinstance(item, TileOutput):
            yield "deposit", int(item), total
            continue
        point_masses += item.point_masses
        for level, n in item.per_level.items():
            per_level[level] = per_level.get(level, 0) + n
        if not item.grids:
            continue
        if DENSITY_FIELD in item.grids:
            mass_on_grid += float(item.grids[DENSITY_FIELD].sum(dtype=np.float64)) * grid.voxel_volume
        sink(np.asarray(item.first), item.grids)
    outside = _outside(rows, scan, grid)
    mass = mass_on_grid if DENSITY_FIELD in requested else float("nan")
    report = ResampleReport(scan.total_mass, mass, scan.count, outside, point_masses, per_level)
    if outside:
        report.notes.append(f"{outside} particles lie outside the bounds and were left out")
    return report


def _outside(rows, scan, grid) -> int:
    """Particles whose support misses the grid (as ``plan_deposit`` counts them): none where
    the grid holds the scan's bounds, else counted in a further read."""
    cells_lo = np.asarray(grid.origin) - 0.5 * np.asarray(grid.spacing)
    cells_hi = cells_lo + np.asarray(grid.shape) * np.asarray(grid.spacing)
    if np.all(scan.lo >= cells_lo) and np.all(scan.hi <= cells_hi):
        return 0
    outside, step = 0, MIN_CHUNK * 100
    for start in range(0, rows.count, step):
        particles = rows.read(start, min(rows.count, start + step))
        centre = grid.to_index(particles.positions).T
        touches = touching_grid(centre, particles.smoothing_lengths, np.asarray(grid.spacing), grid.shape)
        outside += int(np.count_nonzero(~touches))
    return outside
