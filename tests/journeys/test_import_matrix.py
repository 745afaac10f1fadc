"""Every import kind through every output: a grid, a DICOM series, an OME-TIFF with two
channels, SPH particles, an FE mesh and a baked series, each through its command with
``--blend`` (the VolViz engine saved), then F12 as saved and with the scene set up for
Cycles and for EEVEE (``render_setup.set_up_engine``, what ``--render-engine`` saves):
Cycles within its noise of the VolViz engine, EEVEE within its stated bias, and the legends
(one colour bar per channel, titled with it) and a scale bar over a rendered frame."""

import math

import meshio
import numpy as np
import pytest
from test_channel_colours import write_ome_tiff
from test_gallery import volume_bias
from test_readers_formats import write_dicom_series

from fe_meshes import jittered_hexes
from tolerances import EEVEE_VOLUME_BIAS
from volviz_objects import volviz_volumes

pytestmark = [pytest.mark.gpu, pytest.mark.cycles]

SIZE = (48, 36)
SUPERSAMPLE = 4
# Cycles spends its fixed ~7 s building its volume octree before the first sample; 64 spp
# cost little more than 16 and resolve the slivers at a volume's edges that few samples hit.
CYCLES_SPP = 64


def _blob(shape):
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in shape), indexing="ij")
    return np.exp(-(axes[0] ** 2 + 1.4 * axes[1] ** 2 + 0.8 * axes[2] ** 2) * 2.5)


def _grid(folder):
    np.save(folder / "grid.npy", _blob((20, 16, 12)).astype(np.float32))
    return ["import-grid", str(folder / "grid.npy"), "--voxel-size", "0.02"]


def _dicom(folder):
    ct = (1000 * _blob((24, 24, 8)) - 500).astype(np.int16)
    write_dicom_series(folder / "ct", [((0.0, 0.0, 2.0 * k), ct[:, :, k].T) for k in range(8)], spacing=(1.0, 1.0))
    return ["import-grid", str(folder / "ct")]


def _ome_tiff(folder):
    path = folder / "cells.ome.tif"
    write_ome_tiff(path, [(0, 51, 255), (25, 255, 51)], names=["DAPI", "GFP"])  # OME's 8-bit colours
    return ["import-grid", str(path)]


def _particles(folder):
    rng = np.random.default_rng(3)  # a ball of gas, dense to its edge (no outliers to frame)
    direction = rng.normal(size=(4000, 3))
    xyz = 0.5 * direction / np.linalg.norm(direction, axis=1, keepdims=True) * rng.random((4000, 1)) ** (1 / 3)
    np.savetxt(
        folder / "gas.csv", np.c_[xyz, np.full(len(xyz), 1 / 4000)], delimiter=",", header="x,y,z,mass", comments=""
    )
    return ["resample-sph", str(folder / "gas.csv"), "--resolution", "32"]


def _mesh(folder):
    points, hexes = jittered_hexes(n=6, jitter=0.15, seed=2)
    temperature = np.exp(-((points - 0.5) ** 2).sum(axis=1) * 8)
    meshio.write(folder / "part.vtu", meshio.Mesh(points, [("hexahedron", hexes)], point_data={"T": temperature}))
    return ["resample-fe", str(folder / "part.vtu"), "--resolution", "24", "--fields", "T"]


def _series(folder):
    steps = folder / "steps"
    steps.mkdir()
    for k in range(3):
        np.save(steps / f"s_{k:03d}.npy", (_blob((16, 14, 12)) * (1 + 0.3 * k)).astype(np.float32))
    return ["bake", str(steps / "s_000.npy"), "--voxel-size", "0.02"]


KINDS = {"grid": _grid, "dicom_series": _dicom, "ome_tiff_channels": _ome_tiff, "sph": _particles, "fe": _mesh}
KINDS["baked_series"] = _series


def _imported(addon, folder, kind):
    import bpy

    command = KINDS[kind](folder)
    out = ["--out", str(folder / ("movie" if kind == "baked_series" else f"{kind}.vdb"))]
    blend = folder / f"{kind}.blend"
    assert addon.cli.command_line.main([*command, *out, "--blend", str(blend), "--render-engine", "preview"]) == 0
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    assert scene.render.engine == addon.addon.bridge.render_setup.PREVIEW_ENGINE_ID
    scene.render.resolution_x, scene.render.resolution_y = SIZE
    scene.frame_set(scene.frame_end if kind == "baked_series" else scene.frame_current)
    return scene, blend


def _f12(addon, scene, percentage=100):
    scene.render.resolution_percentage = percentage
    image = addon.addon.bridge.frame_output.render_still(scene)[..., :3]
    scene.render.resolution_percentage = 100
    return image


@pytest.mark.parametrize("kind", list(KINDS))
def test_every_import_kind_renders_the_same_in_every_engine_with_its_legends(addon, gpu_info, kind, tmp_path):
    scene, blend = _imported(addon, tmp_path, kind)
    volumes = volviz_volumes(scene)
    assert volumes and all(o.volviz.style == "emission" for o in volumes)
    fine = _f12(addon, scene, 100 * SUPERSAMPLE)
    h, w = SIZE[1], SIZE[0]
    engine = fine.reshape(h, SUPERSAMPLE, w, SUPERSAMPLE, 3).mean(axis=(1, 3))
    world = np.asarray(addon.addon.bridge.scene_snapshot.world_color(scene))
    assert np.abs(engine - world).max() > 0.02, "F12 shows the volume"

    setup = addon.addon.bridge.render_setup
    setup.set_up_engine(scene, "cycles", seed=0)
    runs = []
    for seed in range(3):
        scene.cycles.seed, scene.cycles.samples = seed, CYCLES_SPP
        runs.append(_f12(addon, scene))
    # Two microscope channels overlapping are one medium in every engine (each dims the other).
    result = addon.reference.noise_statistics.compare_to_deterministic(
        np.array(runs), engine, samples_per_pixel=CYCLES_SPP
    )
    assert result.passed, result.as_dict()

    setup.set_up_engine(scene, "eevee")
    scene.eevee.taa_render_samples = 8
    assert abs(volume_bias(_f12(addon, scene), engine, world)) <= EEVEE_VOLUME_BIAS

    # The legends over a frame: a colour bar per volume (per channel), each titled, and a scale bar,
    # at a size they fit in (at 48x36 they have no room, and say so).
    scene.render.resolution_x, scene.render.resolution_y = 640, 480
    layout = addon.addon.bridge.legends.legends_for(
        scene, addon.addon.bridge.scene_snapshot.camera_from_blender(scene), None, True, True
    )
    placed = list(layout)
    assert len(placed) == len(volumes) + 1, [getattr(legend, "ticks", None) for legend, _ in placed]
    if kind == "ome_tiff_channels":
        titles = addon.core.legend.channel_titles([o.name for o in volumes])
        assert sorted(titles) == ["DAPI", "GFP"]
    scale = next(legend for legend, _ in placed if len(legend.ticks) == 1 and legend.ticks[0][1].endswith("m"))
    length, label, px = scale.ticks[0]
    assert math.isfinite(length) and px > 10
