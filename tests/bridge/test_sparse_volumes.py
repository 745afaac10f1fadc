"""Sparse volumes (core/sparse_volume.py): a VDB cloud in a large extent drawn from its
stored bricks. The bricks hold every voxel of the box (absent ones exactly the background),
the sparse draw equals the dense draw of the same volume in every mode, a VDB reads to the
same bricks as its dense copy, and a cloud whose box is too big for a dense texture previews
at full resolution, from Python and from the command line."""

import json

import numpy as np
import pytest

from tolerances import (
    FLOAT32_ROUNDING_REL,
    FLOAT64_ROUNDING_REL,
    SPARSE_FAR_VS_DENSE_ABS,
    SPARSE_INFO_SUM_REL,
    SPARSE_VS_DENSE_ABS,
)
from volviz.core import camera, transfer_function
from volviz.core.empty_space import brick_value_ranges
from volviz.core.lighting import Shading
from volviz.core.preview_settings import PreviewSettings
from volviz.core.sparse_volume import ABSENT, BRICK, STORED, SparseVolume, brick_grid
from volviz.core.volume import Volume

TF = transfer_function.TransferFunction(
    (0.0, 1.0), ((0.0, (0.1, 0.2, 1.0)), (1.0, (1.0, 0.6, 0.1))), ((0.0, 0.0), (0.2, 0.0), (1.0, 30.0))
)


def _blob(shape, centre, radius) -> np.ndarray:
    i, j, k = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    q = ((i - centre[0]) ** 2 + (j - centre[1]) ** 2 + (k - centre[2]) ** 2) / radius**2
    return np.where(q < 1, (1 - q) ** 2, 0).astype(np.float32)


def _cloud(background: float = 0.0) -> Volume:
    """Three blobs in a box of no whole number of bricks, on tilted anisotropic voxels."""
    shape = (70, 53, 90)
    data = sum(_blob(shape, c, r) for c, r in (((20, 15, 25), 9.0), ((50, 40, 70), 12.0), ((66, 10, 85), 5.0)))
    affine = np.diag([0.02, 0.025, 0.015, 1.0])
    affine[:3, :3] = affine[:3, :3] @ np.array([[1.0, 0.2, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]])
    affine[:3, 3] = (1.0, -2.0, 0.5)
    return Volume(data + np.float32(background), affine)


@pytest.mark.parametrize("background", [0.0, 0.25])
def test_stored_bricks_hold_every_voxel_of_the_box(background):
    volume = _cloud(background)
    sparse = SparseVolume.from_volume(volume, background)
    assert 0 < sparse.fill < 0.5
    assert np.array_equal(sparse.dense(), volume.data)  # bit for bit
    # Every absent brick's stored window (the brick and the next voxel along each axis) is
    # all background: a sample there reads exactly what the dense texture holds.
    padded = np.full([BRICK * n + 1 for n in brick_grid(volume.shape)], np.float32(background))
    padded[: volume.shape[0], : volume.shape[1], : volume.shape[2]] = volume.data
    index = sparse.index_grid()
    atlas, (ax, ay, _az) = sparse.atlas(2048), sparse.atlas_layout(2048)
    for b in np.ndindex(index.shape):
        window = padded[tuple(slice(BRICK * v, BRICK * v + STORED) for v in b)]
        slot = int(index[b])
        if slot == ABSENT:
            assert np.all(window == np.float32(background)), b
        else:
            at = (slot % ax, slot // ax % ay, slot // (ax * ay))
            assert np.array_equal(atlas[tuple(slice(STORED * a, STORED * a + STORED) for a in at)], window), b
    assert sparse.stats().sum == pytest.approx(float(volume.data.sum(dtype=np.float64)), rel=FLOAT64_ROUNDING_REL)


def test_brick_ranges_bound_what_every_sample_reads():
    # Empty-space skipping over the sparse volume uses the ranges of the stored bricks; they
    # must hold the range empty_space takes over each brick and its apron.
    volume = _cloud()
    mins, maxs = SparseVolume.from_volume(volume).value_ranges()
    dense_mins, dense_maxs = brick_value_ranges(volume.data)
    assert np.all(mins <= dense_mins) and np.all(maxs >= dense_maxs)
    assert np.count_nonzero(maxs == 0) > 0.3 * maxs.size  # still empty bricks to skip


DRAWS = {
    "composite": PreviewSettings(samples_per_voxel=2.0),
    "composite without skipping": PreviewSettings(samples_per_voxel=2.0, empty_skip=False),
    "pre-integrated": PreviewSettings(pre_integration=True),
    "shaded composite": PreviewSettings(shaded=Shading(gradient="central")),
    "mip": PreviewSettings(mode="mip"),
    "minip": PreviewSettings(mode="minip"),
    "average": PreviewSettings(mode="average"),
    "shaded isosurface": PreviewSettings(mode="iso", iso_value=0.3),
    "clipped": PreviewSettings(clip_planes=((0.3, 0.2, 1.0, -0.9),)),
}


@pytest.mark.gpu
@pytest.mark.parametrize("name", DRAWS)
def test_the_sparse_draw_equals_the_dense_draw(addon, gpu_info, name):
    raymarch = addon.gpu_shaders.raymarch
    volume = _cloud()
    sparse = addon.core.sparse_volume.SparseVolume.from_volume(volume)
    cam = camera.view_camera(volume.world_corners(), 96, 80)
    settings = DRAWS[name]
    dense = raymarch.render_offscreen(raymarch.VolumeResources.create(volume, TF), cam, settings)
    drawn = raymarch.render_offscreen(raymarch.VolumeResources.create_sparse(sparse, TF), cam, settings)
    assert dense[..., :3].max() > 0.3  # the cloud is in view
    assert np.abs(drawn - dense).max() <= SPARSE_VS_DENSE_ABS


@pytest.mark.gpu
@pytest.mark.parametrize("mode", ["mip", "minip"])
@pytest.mark.parametrize("storage", ["dense", "sparse", "8-bit"])
def test_projections_pass_over_bricks_that_cannot_change_them(addon, gpu_info, mode, storage):
    # MIP (MinIP) jumps over a brick whose largest (smallest) value cannot pass the projection
    # so far: most of a sparse volume's ray. The image is the one without the jumps.
    raymarch = addon.gpu_shaders.raymarch
    volume = _cloud()
    if storage == "sparse":
        resources = raymarch.VolumeResources.create_sparse(
            addon.core.sparse_volume.SparseVolume.from_volume(volume), TF
        )
    else:
        resources = raymarch.VolumeResources.create(volume, TF, "float32" if storage == "dense" else "unorm8")
    cam = camera.view_camera(volume.world_corners(), 96, 80)
    jumped = raymarch.render_offscreen(resources, cam, PreviewSettings(mode=mode))
    marched = raymarch.render_offscreen(resources, cam, PreviewSettings(mode=mode, empty_skip=False))
    assert ("RANGE_SKIP", "1") in PreviewSettings(mode=mode).defines
    assert np.array_equal(jumped, marched)


@pytest.mark.gpu
def test_what_needs_a_dense_copy_is_refused(addon, gpu_info):
    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create_sparse(addon.core.sparse_volume.SparseVolume.from_volume(_cloud()), TF)
    cam = camera.view_camera(resources.volume.world_corners(), 16, 16)
    for settings, what in (
        (PreviewSettings(pre_classification=True), "pre-classification"),
        (PreviewSettings(shaded=Shading(gradient="texture")), "a gradient texture"),
    ):
        with pytest.raises(addon.core.errors.VolVizError, match=f"sparse volume .* cannot show {what}"):
            raymarch.render_offscreen(resources, cam, settings)


def _write_vdb(addon, path, pieces):
    """A VDB of float arrays placed at voxel offsets, voxels of 0.01 m."""
    vdb = addon.addon.bridge.vdb_format.openvdb_module()
    grid = vdb.FloatGrid()
    grid.name = "density"
    for offset, array in pieces:
        grid.copyFromArray(np.ascontiguousarray(array), ijk=offset)
    grid.transform = vdb.createLinearTransform(np.diag([0.01, 0.01, 0.01, 1.0]).tolist())
    vdb.write(str(path), grids=[grid])
    return path


@pytest.mark.parametrize("layout", ["one cloud", "clouds across tree nodes and a constant tile"])
def test_a_vdb_reads_to_the_bricks_of_its_dense_copy(addon, tmp_path, layout):
    # The bricks are read where OpenVDB's tree holds anything but the background (128^3
    # regions of its lower internal nodes, tiles of 16x16 bricks a layer): the same bricks as
    # cutting the whole dense box, with pieces across region borders (a negative offset too)
    # and an active tile of a constant (no leaves under it).
    vdb_read = addon.addon.bridge.vdb_read
    vdb_format = addon.addon.bridge.vdb_format
    pieces = [((3, 5, 7), _cloud().data)]
    if layout != "one cloud":
        pieces += [((120, -20, 250), _cloud().data), ((200, 130, 60), _cloud(0.0).data[::-1])]
    path = _write_vdb(addon, tmp_path / "cloud.vdb", pieces)
    if layout != "one cloud":
        vdb = vdb_format.openvdb_module()
        grid = vdb.read(str(path), "density")
        grid.fill((256, 0, 128), (383, 127, 255), 0.5, True)  # one tile of the upper internal node
        vdb.write(str(path), grids=[grid])
    dense = vdb_read.read_vdb(path)[0]
    grid = vdb_read._float_grids(path)[0]
    sparse = addon.core.progress.run_steps(vdb_read.scan_vdb_bricks(path, grid, 1 << 30))
    expected = addon.core.sparse_volume.SparseVolume.from_volume(dense)
    assert sparse.shape == dense.shape and np.allclose(sparse.index_to_world, dense.index_to_world)
    assert len(expected.coords) and expected.fill < 0.5
    order = np.lexsort(sparse.coords.T[::-1])
    assert np.array_equal(sparse.coords[order], expected.coords)
    assert np.array_equal(sparse.bricks[order], expected.bricks)


CLOUD_EDGE = 48  # one piece of the far-flung cloud
FAR = 1000  # voxels between its two pieces: a 1048^3 box, 4.3 GiB dense


def _far_cloud(addon, tmp_path):
    """Two blobs FAR voxels apart on every axis; the upper one (a faint floor of 1e-6 keeps
    its box's faces inside the active box, as a dense texture clamps) is also written alone."""
    piece = _blob((CLOUD_EDGE,) * 3, (CLOUD_EDGE / 2,) * 3, CLOUD_EDGE / 2 - 2) + np.float32(1e-6)
    upper = (FAR, FAR, FAR)
    both = _write_vdb(addon, tmp_path / "far.vdb", [((0, 0, 0), piece), (upper, piece)])
    alone = _write_vdb(addon, tmp_path / "alone.vdb", [(upper, piece)])
    return both, alone


@pytest.mark.gpu
def test_a_cloud_in_a_large_box_previews_from_its_bricks(addon, gpu_info, tmp_path):
    # The box is past the GPU's 1 GiB budget at float32: the dense path would halve it
    # twice. Drawn from its bricks it is at full resolution: equal to the dense draw of its
    # upper piece alone (the rays enter both boxes at the same top face, so the samples sit
    # at the same places), seen from above.
    raymarch = addon.gpu_shaders.raymarch
    vdb_read = addon.addon.bridge.vdb_read
    both, alone = _far_cloud(addon, tmp_path)
    sparse = vdb_read.read_vdb_preview(both)
    assert isinstance(sparse, addon.core.sparse_volume.SparseVolume)
    # Its active box and one voxel of the background around it (a file written elsewhere).
    assert sparse.shape == (FAR + CLOUD_EDGE + 2,) * 3 and sparse.fill < 1e-3
    dense = vdb_read.read_vdb_preview(alone)
    assert isinstance(dense, addon.core.volume.Volume)
    cam = _view_from_above(dense)
    for settings in (PreviewSettings(samples_per_voxel=2.0), PreviewSettings(mode="iso", iso_value=0.4)):
        expected = raymarch.render_offscreen(raymarch.VolumeResources.create(dense, TF), cam, settings)
        drawn = raymarch.render_offscreen(raymarch.VolumeResources.create_sparse(sparse, TF), cam, settings)
        assert expected[..., :3].max() > 0.3
        assert np.abs(drawn - expected).max() <= SPARSE_FAR_VS_DENSE_ABS


def test_the_command_line_previews_a_far_flung_cloud(addon, volviz, tmp_path):
    both, _alone = _far_cloud(addon, tmp_path)
    info = json.loads(volviz("info", both, "--json").stdout.strip().splitlines()[-1])["grids"][0]
    piece = addon.addon.bridge.vdb_read.read_vdb(_alone)[0].data
    assert info["shape"] == [FAR + CLOUD_EDGE + 2] * 3  # the active box and a voxel of background around it
    assert info["sum"] == pytest.approx(2 * float(piece.sum(dtype=np.float64)), rel=SPARSE_INFO_SUM_REL)
    done = volviz("preview", both, "--mode", "mip", "--out", tmp_path / "far.png", "--json")
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["level"] == 0  # full resolution
    sparse = report["sparse"]
    # The bricks whose stored window (box voxels 8b .. 8b + 8) meets a piece; the box starts one
    # voxel of background before the lower piece: 0..6 along each axis for the lower one (box
    # voxels 1..48: brick 6's window starts at 48), 125..131 for the upper one (1001..1048).
    assert sparse["stored_bricks"] == 7**3 + 7**3
    assert sparse["texture_bytes"] < sparse["dense_bytes"] / 100
    assert (tmp_path / "far.png").stat().st_size > 0


def test_a_cloud_too_big_for_its_bricks_is_refused_with_the_numbers(addon, tmp_path):
    vdb_read = addon.addon.bridge.vdb_read
    path = _write_vdb(addon, tmp_path / "dense.vdb", [((0, 0, 0), np.ones((64, 64, 64), np.float32))])
    grid = vdb_read._float_grids(path)[0]
    with pytest.raises(addon.core.errors.VolVizError, match=r"dense\.vdb.*grid 'density'.*262,144 active voxels"):
        addon.core.progress.run_steps(vdb_read.scan_vdb_bricks(path, grid, 1 << 20))
    # Two voxels 10^6 apart: the index of the box's bricks alone could not be a texture.
    accessor = grid.getAccessor()
    accessor.setValueOn((10**6, 10**6, 10**6), 1.0)
    with pytest.raises(addon.core.errors.VolVizError, match="index of its 8\\^3 bricks"):
        addon.core.progress.run_steps(vdb_read.scan_vdb_bricks(path, grid, 1 << 30))


def test_a_voxel_that_is_not_finite_is_refused_naming_it(addon, tmp_path):
    # The dense read refuses a NaN (Volume does); the bricks must too: never a NaN in a texture.
    vdb_read = addon.addon.bridge.vdb_read
    vdb_format = addon.addon.bridge.vdb_format
    piece = _blob((16, 16, 16), (8, 8, 8), 6)
    path = _write_vdb(addon, tmp_path / "nan.vdb", [((0, 0, 0), piece), ((1200,) * 3, piece)])
    vdb = vdb_format.openvdb_module()
    grid = vdb.read(str(path), "density")
    grid.getAccessor().setValueOn((1203, 1204, 1205), float("nan"))  # copyFromArray drops NaNs
    vdb.write(str(path), grids=[grid])
    with pytest.raises(
        addon.core.errors.VolVizError, match=r"nan\.vdb.*grid 'density'.*nan at voxel \(1203, 1204, 1205\)"
    ):
        vdb_read.read_vdb_preview(path)


def _view_from_above(volume, size=64):
    """An orthographic camera straight down over the middle of ``volume``'s box, its view
    inside the box's footprint."""
    centre = volume.world_corners().mean(axis=0)
    c2w = camera.look_at(centre + (0, 0, 5.0), centre, up=(0, 1, 0))
    return camera.Camera.orthographic(c2w, size, size, 0.4, clip_start=1.0, clip_end=30.0)


@pytest.mark.gpu
def test_a_far_flung_cloud_imports_in_place_and_f12_draws_it_saved_and_reopened(addon, scene, gpu_info, tmp_path):
    # The user's path: File > Import the VDB (linked where it is: its stats from its bricks),
    # F12 with the VolViz engine, save, reopen, F12 again: each equal to the dense draw of
    # the upper piece alone, with the object's own TF and settings.
    import bpy

    both, alone = _far_cloud(addon, tmp_path)
    assert bpy.ops.volviz.import_grid(filepath=str(both), frame_camera=False) == {"FINISHED"}
    obj = bpy.context.active_object
    assert bpy.path.abspath(obj.data.filepath) == str(both)
    dense = addon.addon.bridge.vdb_read.read_vdb_preview(alone)
    cam = _view_from_above(dense)
    addon.addon.bridge.scene_setup.add_camera(scene, cam)
    scene.render.engine = "VOLVIZ"
    scene.render.film_transparent = True
    scene.render.resolution_x, scene.render.resolution_y = cam.width, cam.height
    scene.render.resolution_percentage = 100
    tf_settings, object_settings = addon.addon.bridge.tf_settings, addon.addon.bridge.object_settings
    raymarch = addon.gpu_shaders.raymarch
    tf = tf_settings.transfer_function_of(obj.volviz)
    settings = object_settings.preview_settings_of(obj, dense)
    expected = raymarch.render_offscreen(raymarch.VolumeResources.create(dense, tf), cam, settings)
    assert expected[..., 3].max() > 0.1  # the default TF (extinction for the whole 10 m box) is faint here
    image = addon.addon.bridge.render_setup.render_with_engine(scene)
    assert np.abs(image - expected).max() <= SPARSE_FAR_VS_DENSE_ABS
    addon.addon.bridge.preview_cache.resources_for(obj)
    assert "stored bricks" in addon.addon.bridge.preview_cache.shown_bricks(obj)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "far.blend"))
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "far.blend"))
    reopened = addon.addon.bridge.render_setup.render_with_engine(bpy.context.scene)
    assert np.abs(reopened - expected).max() <= SPARSE_FAR_VS_DENSE_ABS


def test_a_clouds_bricks_are_read_again_from_the_brick_cache_while_its_vdb_is_the_same(addon, tmp_path, monkeypatch):
    # The first preview read scans OpenVDB's tree for the bricks and keeps them in the brick
    # cache (the user's cache folder, nothing beside the VDB); the next read is the cache's,
    # bit for bit the scan's. A VDB written again (new values, same name) is scanned again;
    # a damaged entry is a miss, never a wrong read.
    brick_cache = addon.core.brick_cache
    vdb_read = addon.addon.bridge.vdb_read
    scans = []
    real_scan = vdb_read.scan_vdb_bricks

    def counted(*args, **kwargs):  # the real scan, counted
        scans.append(args[0])
        return real_scan(*args, **kwargs)

    monkeypatch.setattr(vdb_read, "scan_vdb_bricks", counted)
    piece = _blob((CLOUD_EDGE,) * 3, (CLOUD_EDGE / 2,) * 3, CLOUD_EDGE / 2 - 2) + np.float32(1e-6)
    path = _write_vdb(addon, tmp_path / "cloud.vdb", [((0, 0, 0), piece), ((FAR,) * 3, piece)])
    first = vdb_read.read_vdb_preview(path)
    again = vdb_read.read_vdb_preview(path)
    assert isinstance(again, addon.core.sparse_volume.SparseVolume) and len(scans) == 1
    for name in ("coords", "bricks", "index_to_world"):
        np.testing.assert_array_equal(getattr(again, name), getattr(first, name))
    assert (again.shape, again.background, again.field_name) == (first.shape, first.background, first.field_name)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.vdb"]
    path = _write_vdb(addon, path, [((0, 0, 0), 0.5 * piece), ((FAR,) * 3, 0.5 * piece)])
    changed = vdb_read.read_vdb_preview(path)
    assert len(scans) == 2
    assert changed.values().max() == pytest.approx(0.5 * first.values().max(), rel=FLOAT32_ROUNDING_REL)
    bricks_file = brick_cache.root() / f"{brick_cache._stem(path, 'density')}.bricks.npy"
    bricks_file.write_bytes(bricks_file.read_bytes()[:-100])  # cut short
    damaged = vdb_read.read_vdb_preview(path)
    assert len(scans) == 3
    np.testing.assert_array_equal(damaged.bricks, changed.bricks)


def test_the_brick_cache_keeps_under_its_limit_by_removing_the_entries_used_longest_ago(addon, tmp_path):
    import os

    brick_cache = addon.core.brick_cache
    for number, used in enumerate((300, 100, 200)):  # entry 1 used longest ago, then 2
        (tmp_path / f"e{number}.bricks.npy").write_bytes(bytes(1000))
        meta = tmp_path / f"e{number}.meta.npz"
        meta.write_bytes(bytes(24))
        os.utime(meta, ns=(used * 10**9, used * 10**9))
    brick_cache.trim(tmp_path, 2100)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "e0.bricks.npy",
        "e0.meta.npz",
        "e2.bricks.npy",
        "e2.meta.npz",
    ]
    brick_cache.trim(tmp_path, 1100)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e0.bricks.npy", "e0.meta.npz"]
