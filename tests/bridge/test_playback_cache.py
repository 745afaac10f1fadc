"""The volume movies' playback cache: steps played once are read back from raw files on
disk, the same voxels, level and brick ranges as decoding the VDB (bit for bit in float32,
within the half-float bound in half), and never a stale or damaged entry."""

import os

import numpy as np
import pytest
from test_volume_series import _peak, _playing, blob_centre

from tolerances import HALF_FLOAT_RELATIVE, PLAYBACK_PEAK_VOXELS


def _decoded_from_vdb(addon, path, field, limit):
    """The oracle: the step decoded from its VDB as the preview fits it, with its ranges."""
    from volviz.core.empty_space import brick_value_ranges

    volume, level = addon.gpu_shaders.volume_fit.fit_to_gpu(
        addon.addon.bridge.vdb_read.read_vdb(path, field or None)[0], limit=limit
    )
    return volume, level, brick_value_ranges(volume.data)


def _play(scene, prefetch, cache, obj, frames):
    for frame in frames:
        scene.frame_set(frame)
        prefetch.PREFETCHER.wait_all()
        resources = cache.resources_for(obj)
        np.testing.assert_allclose(_peak(resources.volume), blob_centre(frame - 1), atol=PLAYBACK_PEAK_VOXELS)


def test_a_movie_played_once_replays_from_the_cache_bit_for_bit(addon, gpu_info, scene, tmp_path, monkeypatch):
    # The first pass decodes every step from its VDB and writes it to .volviz-playback
    # beside the VDBs; after the decoded steps are dropped, the second pass reads every
    # step back from there (no VDB decoded) and shows the right blob at every frame; the
    # entries hold exactly what decoding the VDB gives.
    obj, result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=5)
    stats, field = prefetch.STATS, obj.volviz.field_name
    hits, writes = stats.cache_hits, stats.cache_writes
    _play(scene, prefetch, cache, obj, range(1, 6))
    assert (stats.cache_hits - hits, stats.cache_writes - writes) == (0, 5)
    folder = result.files[0].parent / addon.core.playback_cache.FOLDER
    assert len(list(folder.glob("*.meta.npz"))) == 5
    prefetch.PREFETCHER.clear()
    cache.clear()
    _play(scene, prefetch, cache, obj, range(1, 6))
    assert (stats.cache_hits - hits, stats.cache_writes - writes) == (5, 5)
    limit = prefetch.PREFETCHER._texture_limit()
    for path in result.files:
        entry = addon.core.playback_cache.read(path, field, limit)
        volume, level, (mins, maxs) = _decoded_from_vdb(addon, path, field, limit)
        assert entry.volume.data.dtype == np.float32
        assert np.array_equal(entry.volume.data, volume.data)
        assert np.array_equal(entry.volume.index_to_world, volume.index_to_world)
        assert (entry.volume.field_name, entry.volume.units, entry.level) == (volume.field_name, volume.units, level)
        assert np.array_equal(entry.brick_ranges[0], mins) and np.array_equal(entry.brick_ranges[1], maxs)


def test_a_changed_or_damaged_entry_is_decoded_again(addon, gpu_info, scene, tmp_path, monkeypatch):
    # A VDB written again (new content) makes its entry stale; a voxel file cut short or a
    # meta file without its voxels is damaged: each is a miss, decoded from the VDB (the new
    # content shown, not the old), and written again.
    from volviz.core.volume import Volume

    obj, result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=3)
    pc, field = addon.core.playback_cache, obj.volviz.field_name
    _play(scene, prefetch, cache, obj, range(1, 4))
    limit = prefetch.PREFETCHER._texture_limit()
    first, second, third = result.files
    old = addon.addon.bridge.vdb_read.read_vdb(first, field)[0]
    addon.addon.bridge.vdb_write.write_vdb(first, [Volume(old.data[::-1].copy(), old.index_to_world, field_name=field)])
    assert pc.read(first, field, limit) is None
    voxels = pc.folder_for(second) / f"{second.name}.{field}.{limit}.npy"
    with open(voxels, "r+b") as handle:
        handle.truncate(os.path.getsize(voxels) // 2)
    assert pc.read(second, field, limit) is None
    os.remove(pc.folder_for(third) / f"{third.name}.{field}.{limit}.npy")
    assert pc.read(third, field, limit) is None
    writes = prefetch.STATS.cache_writes
    prefetch.PREFETCHER.clear()
    cache.clear()
    scene.frame_set(1)
    prefetch.PREFETCHER.wait_all()
    shown = cache.resources_for(obj).volume
    np.testing.assert_allclose(
        _peak(shown), [old.data.shape[0] - 1 - blob_centre(0)[0], *blob_centre(0)[1:]], atol=PLAYBACK_PEAK_VOXELS
    )
    _play(scene, prefetch, cache, obj, (2, 3))
    assert prefetch.STATS.cache_writes - writes == 3
    for path in result.files:
        exact = _decoded_from_vdb(addon, path, field, limit)[0].data
        assert np.array_equal(pc.read(path, field, limit).volume.data, exact)


def test_half_float_entries_hold_the_voxels_within_the_half_bound(addon, gpu_info, scene, tmp_path, monkeypatch):
    # Half floats on disk: every voxel within max(2^-11 |v|, 2^-25) of the VDB's (the
    # rounding of a half float), half the bytes of float32.
    obj, result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=2)
    monkeypatch.setattr(prefetch, "PLAYBACK_CACHE_PRECISION", "half")
    pc, field = addon.core.playback_cache, obj.volviz.field_name
    _play(scene, prefetch, cache, obj, (1, 2))
    limit = prefetch.PREFETCHER._texture_limit()
    for path in result.files:
        entry = pc.read(path, field, limit)
        exact = _decoded_from_vdb(addon, path, field, limit)[0].data
        bound = np.maximum(HALF_FLOAT_RELATIVE * np.abs(exact), pc.HALF_ABSOLUTE_ERROR)
        assert np.all(np.abs(entry.volume.data - exact) <= bound)
        assert not np.array_equal(entry.volume.data, exact)  # it is half floats, not float32
        stored = np.load(pc.folder_for(path) / f"{path.name}.{field}.{limit}.npy", mmap_mode="r")
        assert stored.dtype == np.float16


def test_the_preference_turns_the_cache_off(addon, gpu_info, scene, tmp_path, monkeypatch):
    # Preferences > Playback Cache: Off decodes every step from its VDB and writes nothing;
    # the memory budgets beside it apply when edited.
    import bpy

    obj, result, prefetch, cache = _playing(addon, scene, tmp_path, monkeypatch, steps=2)
    prefs = bpy.context.preferences.addons[addon.__name__].preferences
    monkeypatch.setattr(prefetch, "MEMORY_BUDGET", prefetch.MEMORY_BUDGET)
    decode_mb = prefs.decode_budget_mb
    prefs.decode_budget_mb = 3
    assert prefetch.MEMORY_BUDGET == 3 << 20
    prefs.decode_budget_mb = decode_mb
    monkeypatch.setattr(prefetch, "USE_PLAYBACK_CACHE", True)
    prefs.playback_cache = "OFF"
    try:
        assert prefetch.USE_PLAYBACK_CACHE is False
        writes = prefetch.STATS.cache_writes
        _play(scene, prefetch, cache, obj, (1, 2))
        assert prefetch.STATS.cache_writes == writes
        assert not (result.files[0].parent / addon.core.playback_cache.FOLDER).exists()
    finally:
        prefs.playback_cache = "float32"
    assert prefetch.USE_PLAYBACK_CACHE is True and prefetch.PLAYBACK_CACHE_PRECISION == "float32"


def test_an_unknown_precision_is_refused(addon):
    with pytest.raises(ValueError, match="precision"):
        addon.core.playback_cache.write(__file__, None, 1, None, "bfloat16")
