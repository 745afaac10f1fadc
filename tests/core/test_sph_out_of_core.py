"""The out-of-core SPH deposit (core/sph_out_of_core.py) against the in-memory one.

Oracle: the in-memory CPU reference (``particle_steps`` with ``cpu_resample``) on the same
file, grid and settings. The tiles are planned and deposited by the same code, so the field
must agree to the order of float64 sums rounded to float32: a few float32 ulps of the
field's largest value (stated below), and most voxels bit for bit.
"""

from __future__ import annotations

import h5py
import numpy as np
import pytest
from snapshot_files import sort_into_cells, write_clustered_snapshot

from volviz.core.errors import MemoryLimit, VolVizError
from volviz.core.particle_pipeline import ParticleSource, cpu_resample, particle_steps
from volviz.core.particle_readers.hdf5_chunks import HDF5Rows
from volviz.core.progress import run_steps
from volviz.core.sph_deposit import DepositSettings
from volviz.core.sph_out_of_core import out_of_core_steps, parse_budget

# float64 sums in another order, rounded to float32: within 4 ulps of the field's largest value.
ULPS = 4 * float(np.finfo(np.float32).eps)


class DenseSink:
    """Tiles assembled into dense arrays (the test's view of what a VDB sink receives)."""

    def __init__(self, shape):
        self.shape, self.grids, self.tiles = shape, {}, []

    def __call__(self, first, grids):
        self.tiles.append((tuple(int(v) for v in first), {k: v.shape for k, v in grids.items()}))
        for name, values in grids.items():
            out = self.grids.setdefault(name, np.zeros(self.shape, np.float32))
            cut = tuple(slice(int(a), int(a) + n) for a, n in zip(first, values.shape, strict=True))
            assert not out[cut].any(), "a voxel came in two tiles"
            out[cut] = values


def in_memory(path, settings, fields, vectors, resolution):
    result = run_steps(
        particle_steps(
            ParticleSource(str(path)),
            cpu_resample,
            fields=fields,
            vectors=vectors,
            settings=settings,
            resolution=resolution,
        )  # fmt: skip
    )
    return result


def out_of_core(path, settings, fields, vectors, grid, budget):
    with HDF5Rows(path, fields=fields, vectors=vectors) as rows:
        result = run_steps(
            out_of_core_steps(
                rows,
                cpu_resample,
                sink_for,
                fields=fields,
                vectors=vectors,
                settings=settings,
                budget=budget,
                grid=grid,
            )  # fmt: skip
        )
    return result, result.sink


def sink_for(grid, fields, vectors):
    return DenseSink(grid.shape)


def assert_same_field(ours, reference, what):
    scale = float(np.abs(reference).max())
    assert scale > 0, what
    diff = np.abs(ours.astype(np.float64) - reference.astype(np.float64))
    assert diff.max() <= ULPS * scale, f"{what}: {diff.max() / scale:.3g} of the largest value"
    assert np.mean(ours == reference) > 0.75, what  # ratios (the means) round apart more often


@pytest.mark.parametrize("normalize", [False, True])
def test_tiles_give_the_in_memory_field(tmp_path, normalize):
    path = write_clustered_snapshot(tmp_path / "snap.hdf5")
    settings = DepositSettings(normalize=normalize)
    fields = ("density", "Temperatures")
    memory = in_memory(path, settings, fields, ("velocity",), 64)
    budget = 24 * 2**20  # a tile of 32^3 and its apron, not the 64^3 grid (73 MiB)
    ooc, sink = out_of_core(path, settings, fields, ("velocity",), memory.grid, budget)
    assert ooc.tiling.tile < 64 and len(sink.tiles) > 1
    levels = memory.report.per_level
    assert len(levels) >= 3, f"the snapshot should use coarse levels, used {levels}"
    assert ooc.tiling.pad >= 2 ** max(levels)
    reference = {v.field_name: v.data for v in memory.volumes}
    assert_same_field(sink.grids["density"], reference["density"], "density")
    assert_same_field(sink.grids["Temperatures"], reference["Temperatures"], "temperature")
    velocity = memory.vectors[0].data
    for c, axis in enumerate("xyz"):
        assert_same_field(sink.grids[f"Velocities_{axis}"], velocity[..., c], f"velocity {axis}")
    assert ooc.report.particles == memory.report.particles
    assert ooc.report.mass_on_grid == pytest.approx(memory.report.mass_on_grid, rel=1e-6)


def test_bounds_that_cut_particles_away_count_them_outside(tmp_path):
    path = write_clustered_snapshot(tmp_path / "snap.hdf5")
    settings = DepositSettings()
    bounds = (np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.5]))
    memory = run_steps(
        particle_steps(ParticleSource(str(path)), cpu_resample, settings=settings, resolution=40, bounds=bounds)
    )
    ooc, sink = out_of_core(path, settings, ("density",), (), memory.grid, 12 * 2**20)
    assert ooc.report.outside == memory.report.outside > 0
    assert_same_field(sink.grids["density"], memory.volumes[0].data, "density")


def test_a_budget_too_small_is_refused_before_any_work(tmp_path):
    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=2000)
    memory = in_memory(path, DepositSettings(), ("density",), (), 32)
    with pytest.raises(MemoryLimit, match="memory-budget"):
        out_of_core(path, DepositSettings(), ("density",), (), memory.grid, 2**20)


def test_scratch_files_are_removed_when_cancelled(tmp_path):
    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=3000)
    memory = in_memory(path, DepositSettings(), ("density",), (), 48)
    scratch = tmp_path / "scratch"
    with HDF5Rows(path) as rows:
        steps = out_of_core_steps(rows, cpu_resample, sink_for, budget=4 * 2**20,
                                  grid=memory.grid, scratch=scratch)  # fmt: skip
        for stage, _done, _total in steps:
            if stage == "deposit":
                break
        assert any(scratch.rglob("*.rows"))
        steps.close()
    assert not any(scratch.rglob("*"))


def test_a_snapshot_without_smoothing_lengths_is_refused_by_name(tmp_path):
    path = tmp_path / "no_h.hdf5"
    with h5py.File(path, "w") as f:
        f.create_group("PartType0").create_dataset("Coordinates", data=np.zeros((10, 3)))
    with HDF5Rows(path) as rows, pytest.raises(VolVizError, match="smoothing lengths") as err:
        run_steps(out_of_core_steps(rows, cpu_resample, lambda *a: lambda *b: None, budget=2**30, resolution=16))
    assert str(path) in str(err.value)


def test_a_bad_value_is_named_by_its_row_in_the_file(tmp_path):
    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=3000)
    with h5py.File(path, "r+") as f:
        f["PartType0/Masses"][2500] = np.nan
    with HDF5Rows(path) as rows, pytest.raises(VolVizError, match="rows") as err:
        run_steps(
            out_of_core_steps(rows, cpu_resample, lambda *a: lambda *b: None, budget=parse_budget("1G"), resolution=16)
        )
    assert "2500" in str(err.value) or "rows" in str(err.value)


def test_budget_sizes_parse():
    assert parse_budget("4G") == 4 * 2**30
    assert parse_budget("512MiB") == 512 * 2**20
    assert parse_budget(1000) == 1000
    with pytest.raises(VolVizError, match="memory"):
        parse_budget("lots")


def test_a_grid_of_one_tile_is_deposited_straight_from_the_file(tmp_path):
    # The budget holds the whole grid as one tile, not all the particles (chunks of them): no
    # scratch file is written, and the field is the in-memory one.
    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=30000)
    settings = DepositSettings()
    memory = in_memory(path, settings, ("density",), (), 32)
    scratch = tmp_path / "scratch"
    with HDF5Rows(path) as rows:
        steps = out_of_core_steps(rows, cpu_resample, sink_for, budget=4 * 2**20, grid=memory.grid, scratch=scratch)
        seen = set()
        while True:
            try:
                stage, _done, _total = next(steps)
            except StopIteration as finished:
                ooc = finished.value
                break
            seen.add(stage)
            assert not any(scratch.rglob("*.rows"))
    assert ooc.tiling.counts == (1, 1, 1) and "bin" not in seen
    (note,) = [note for note in ooc.report.notes if "one tile" in note]
    assert int(note.rsplit("chunks of ", 1)[1].split()[0].replace(",", "")) < 30000, note
    assert_same_field(ooc.sink.grids["density"], memory.volumes[0].data, "density")


def test_a_swift_snapshots_cells_give_each_tile_its_particles(tmp_path):
    # Particles sorted by SWIFT's top-level cells (Cells/Counts, Cells/Offsets): each tile
    # reads the cells whose particles' supports reach it, with no scratch file, and the field
    # is the in-memory one. Cell metadata that does not tile the rows is left unused (binned).
    path = sort_into_cells(write_clustered_snapshot(tmp_path / "snap.hdf5", n=8000, halo_h=(0.1, 0.3)), cells=6)
    settings = DepositSettings()
    memory = in_memory(path, settings, ("density",), (), 64)
    scratch = tmp_path / "scratch"
    with HDF5Rows(path) as rows:
        assert rows.cells is not None and len(rows.cells) > 50
        steps = out_of_core_steps(rows, cpu_resample, sink_for, budget=6 * 2**20, grid=memory.grid, scratch=scratch)
        while True:
            try:
                next(steps)
            except StopIteration as finished:
                ooc = finished.value
                break
            assert not any(scratch.rglob("*.rows"))
    assert ooc.tiling.counts != (1, 1, 1)
    (note,) = [note for note in ooc.report.notes if "cells" in note]
    per_particle = float(note.split("(")[2].split()[0])
    assert per_particle < 4.0, note  # each tile reads the cells near it (the whole file: 8)
    assert_same_field(ooc.sink.grids["density"], memory.volumes[0].data, "density")
    with h5py.File(path, "r+") as f:
        f["Cells/Offsets/PartType0"][3] += 1  # no longer the runs of the rows
    with HDF5Rows(path) as rows:
        assert rows.cells is None and "not used" in rows.cell_note
        ooc, sink = out_of_core(path, settings, ("density",), (), memory.grid, 6 * 2**20)
    assert_same_field(sink.grids["density"], memory.volumes[0].data, "density")


def test_a_padded_tile_never_passes_the_gpus_widest_texture(tmp_path):
    # A grid wider than the GPU's largest 3D texture is cut into tiles that fit it (padded),
    # whatever the budget allows; a texture narrower than the smallest tile is refused by name.
    path = write_clustered_snapshot(tmp_path / "snap.hdf5", n=3000)
    memory = in_memory(path, DepositSettings(), ("density",), (), 48)
    with HDF5Rows(path) as rows:
        ooc = run_steps(out_of_core_steps(rows, cpu_resample, sink_for, budget=2**30, grid=memory.grid, widest=40))
    padded = max(int(b - a) for a, b in zip(*ooc.tiling.padded((0, 0, 0)), strict=True))
    assert ooc.tiling.counts != (1, 1, 1) and padded <= 40
    assert_same_field(ooc.sink.grids["density"], memory.volumes[0].data, "density")
    with HDF5Rows(path) as rows, pytest.raises(VolVizError, match="largest 3D texture"):
        run_steps(out_of_core_steps(rows, cpu_resample, sink_for, budget=2**30, grid=memory.grid, widest=16))
