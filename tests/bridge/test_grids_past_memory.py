"""Grid files past memory (a dense float32 array would not fit) imported as their stored
bricks (``core.readers.sparse_grids``, ``import_grid.read_past_memory``): read a layer of
bricks at a time through a memory map, written to a sparse VDB.

Oracle: the array itself (NumPy wrote it), read back from the VDB with memory to spare: equal
voxel for voxel (float32 copies, no arithmetic). Memory is made scarce by replacing what the
kernel says is available, so that the dense read is refused as it would be for 2048^3."""

from __future__ import annotations

import numpy as np
import pytest

SHAPE = (203, 48, 40)  # layers of bricks that end part-way, along every axis


def _cloud(shape=SHAPE):
    i, j, k = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    field = np.zeros(shape, np.float32)
    for centre, radius in (((30, 20, 18), 4.0), ((170, 30, 12), 5.0)):
        r2 = (i - centre[0]) ** 2 + (j - centre[1]) ** 2 + (k - centre[2]) ** 2
        field += np.where(r2 < radius**2, np.exp(-r2 / radius**2), 0).astype(np.float32)
    return field


def _write(kind, path, field):
    if kind == "npy":
        np.save(path, field)
        return path, {}
    if kind == "raw":
        field.T.tofile(path)  # x fastest
        return path, {"shape": SHAPE, "dtype": "float32"}
    import nrrd

    nrrd.write(str(path), field, {"encoding": "raw", "space directions": np.eye(3) * 0.01, "space": "RAS"})
    return path, {}


@pytest.fixture
def scarce_memory(addon, monkeypatch):
    memory_budget = addon.core.memory_budget
    monkeypatch.setattr(memory_budget, "available_memory_bytes", lambda: 2**20)  # 1 MiB; the dense box is 1.5


@pytest.mark.parametrize("kind, suffix", [("npy", ".npy"), ("raw", ".raw"), ("nrrd", ".nrrd")])
def test_a_cloud_past_memory_imports_as_its_bricks(addon, tmp_path, monkeypatch, scene, kind, suffix):
    field = _cloud()
    path, options = _write(kind, tmp_path / f"cloud{suffix}", field)
    import_grid = addon.addon.bridge.import_grid
    with monkeypatch.context() as scarce:
        scarce.setattr(addon.core.memory_budget, "available_memory_bytes", lambda: 2**20)
        with pytest.raises(addon.core.errors.MemoryLimit):
            addon.core.readers.read_grid(path, **options)  # the dense read is refused
        result = import_grid.import_grid(path, tmp_path / "cloud.vdb", collection=scene.collection, **options)
    (volume,) = result.volumes
    assert isinstance(volume, addon.core.sparse_volume.SparseVolume) and volume.shape == SHAPE
    assert 0 < volume.fill < 0.2
    (back,) = addon.addon.bridge.vdb_read.read_vdb(tmp_path / "cloud.vdb")  # dense, over its active box
    first = np.linalg.solve(volume.index_to_world, back.index_to_world[:, 3])[:3]
    assert np.allclose(first, np.round(first), atol=1e-6)
    first = np.round(first).astype(int)
    placed = np.zeros(np.maximum(SHAPE, first + back.data.shape) - np.minimum(first, 0), np.float32)
    at = first - np.minimum(first, 0)
    placed[
        at[0] : at[0] + back.data.shape[0], at[1] : at[1] + back.data.shape[1], at[2] : at[2] + back.data.shape[2]
    ] = back.data
    start = -np.minimum(first, 0)
    expected = np.zeros_like(placed)
    expected[start[0] : start[0] + SHAPE[0], start[1] : start[1] + SHAPE[1], start[2] : start[2] + SHAPE[2]] = field
    assert np.array_equal(placed, expected)
    assert len(result.object_names) == 1


def test_a_field_that_fills_its_box_is_refused_by_name(addon, tmp_path, scarce_memory):
    path = tmp_path / "dense.npy"
    np.save(path, np.random.default_rng(1).random(SHAPE, dtype=np.float32) + 1.0)
    with pytest.raises(addon.core.errors.MemoryLimit, match="fills its box") as err:
        addon.addon.bridge.import_grid.import_grid(path, tmp_path / "dense.vdb")
    assert str(path) in str(err.value)
    assert not (tmp_path / "dense.vdb").exists()


def test_a_nan_in_a_grid_past_memory_is_refused_naming_its_voxel(addon, tmp_path, scarce_memory):
    field = _cloud()
    field[150, 7, 33] = np.nan
    path = tmp_path / "nan.npy"
    np.save(path, field)
    with pytest.raises(addon.core.errors.VolVizError, match=r"\(150, 7, 33\)") as err:
        addon.addon.bridge.import_grid.import_grid(path, tmp_path / "nan.vdb")
    assert str(path) in str(err.value)
