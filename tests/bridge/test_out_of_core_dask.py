"""Out-of-core tiles spread over a local Dask cluster (``particles_out_of_core.dask_tiles``):
the VDB equals the one deposited here, bit for bit (the CPU pass is deterministic, and each
voxel comes from one tile, whichever worker made it and whenever it came back)."""

from __future__ import annotations

import numpy as np
from snapshot_files import write_clustered_snapshot


def _grids(addon, path):
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    out = {}
    for grid in vdb.readAll(str(path))[0]:
        (lo, hi) = grid.evalActiveVoxelBoundingBox()
        values = np.zeros([b - a + 1 for a, b in zip(lo, hi, strict=True)], np.float32)
        grid.copyToArray(values, ijk=lo)
        out[grid.name] = (tuple(lo), values, grid.activeVoxelCount())
    return out


def test_tiles_on_two_workers_equal_the_tiles_here(addon, tmp_path):
    ooc = addon.addon.bridge.particles_out_of_core
    snap = write_clustered_snapshot(tmp_path / "snap.hdf5", n=8000)
    source = addon.api.resample.sph_source(snap)
    options = {"backend": "cpu", "fields": ("density",), "resolution": 48}
    here, here_vdb = ooc.resample_out_of_core(source, 4 * 2**20, tmp_path / "here.vdb", **options)
    spread, spread_vdb = ooc.resample_out_of_core(source, 4 * 2**20, tmp_path / "spread.vdb", workers=2, **options)
    assert len(here.report.per_level) and here.tiling.counts != (1, 1, 1)
    assert spread.report.as_dict() == here.report.as_dict()
    a, b = _grids(addon, here_vdb), _grids(addon, spread_vdb)
    assert a.keys() == b.keys() == {"density"}
    assert a["density"][0] == b["density"][0] and a["density"][2] == b["density"][2]
    assert np.array_equal(a["density"][1], b["density"][1])
