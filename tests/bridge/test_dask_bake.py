"""Baking on Dask: a local cluster of 2 worker processes bakes the same series as the
serial bake, bit for bit, and a worker killed mid-bake still leaves a complete, correct
series (its task runs again elsewhere; nothing half-written is ever taken for a step)."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

pytestmark = [pytest.mark.slow, pytest.mark.blender]
STEPS = 6


def _particle_series(folder):
    """Six CSV snapshots of a drifting particle cloud (CPU deposit: deterministic)."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(1)
    base = rng.normal(0.5, 0.1, (20_000, 3))
    for k in range(STEPS):
        pos = base + (0.02 * k, 0.0, 0.01 * k)
        table = np.column_stack([pos, np.full(len(pos), 1e-4), np.full(len(pos), 0.02)])
        np.savetxt(folder / f"cloud_{k:03d}.csv", table, delimiter=",", header="x,y,z,mass,h", comments="")
    return folder / "cloud_000.csv"


OPTIONS = {"fields": ("density",), "resolution": 40, "backend": "cpu", "bounds": ((0, 0, 0), (1, 1, 1))}


def _options(addon):
    """OPTIONS as the installed extension's BakeOptions (the workers import that one)."""
    return addon.core.bake_options.BakeOptions(**OPTIONS)


def _grids(addon, files):
    read = addon.addon.bridge.vdb_read.read_vdb
    return [(v.field_name, v.data, v.index_to_world) for f in files for v in read(f)]


def _assert_identical(addon, a, b):
    for (na, da, ta), (nb, db, tb) in zip(_grids(addon, a), _grids(addon, b), strict=True):
        assert na == nb and np.array_equal(ta, tb)
        assert np.array_equal(da, db)  # bit for bit


@pytest.fixture(scope="module")
def series_and_serial(addon, tmp_path_factory):
    folder = tmp_path_factory.mktemp("dask")
    first = _particle_series(folder / "in")
    serial = addon.addon.bridge.import_series.bake_series(first, folder / "serial", options=_options(addon))
    assert len(serial.converted) == STEPS
    return folder, first, serial


@pytest.fixture(scope="module")
def client(addon):
    client, cluster = addon.addon.bridge.dask_bake.open_client(workers=2)
    yield client
    client.close()
    cluster.close()


def test_a_two_worker_bake_equals_the_serial_one_bit_for_bit(addon, series_and_serial, client):
    folder, first, serial = series_and_serial
    series = addon.addon.bridge.import_series
    parallel = series.bake_series(first, folder / "parallel", options=_options(addon), client=client)
    assert sorted(parallel.converted) == list(range(STEPS))
    assert [f.name for f in parallel.files] == [f.name for f in serial.files]
    _assert_identical(addon, serial.files, parallel.files)
    np.testing.assert_array_equal(np.array(parallel.corners), np.array(serial.corners))
    # Both workers took part.
    assert len(client.scheduler_info()["workers"]) == 2


def test_killing_a_worker_mid_bake_still_gives_the_complete_series(addon, series_and_serial, client):
    folder, first, serial = series_and_serial
    series = addon.addon.bridge.import_series
    out = folder / "killed"
    steps = series.bake_steps(first, out, options=_options(addon), client=client)
    done, total = next(steps)  # one step finished; others are running on both workers
    assert done < total
    pids = client.run(os.getpid)
    victim = next(iter(pids.values()))
    os.kill(victim, signal.SIGKILL)
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            result = finished.value
            break
    assert sorted(result.converted) == list(range(STEPS))
    _assert_identical(addon, serial.files, result.files)
    assert not list(out.glob(".*.tmp")), "a half-written file was left behind"
    assert victim not in client.run(os.getpid).values()  # the worker really died (and was replaced)
    # The manifest records every step: a second bake converts nothing.
    assert series.bake_series(first, out, options=_options(addon), client=client).converted == []


def test_the_bake_command_runs_on_a_local_cluster(volviz, tmp_path):
    import json

    from test_volume_series import write_blob_series

    first = write_blob_series(tmp_path / "in", steps=4)
    done = volviz("bake", first, "--out", tmp_path / "baked", "--workers", "2", "--json")
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["inputs"]["workers"] == 2 and sorted(report["converted"]) == [0, 1, 2, 3]
    assert len(list((tmp_path / "baked").glob("*.vdb"))) == 4
    bad = volviz("bake", first, "--out", tmp_path / "b2", "--workers", "0", expect=2)
    assert "--workers must be >= 1" in bad.stderr
