"""VolViz as a Python library (``import volviz``), as a script or a notebook uses it, in one
process: each verb's journey through the public API (read -> preview -> scene -> render ->
check), its results against the command line's on the same input (bit for bit where both
are deterministic), an exception type for each refusal with the command line's message, and
the session still usable after bad input or an interrupt.

The library's session is this process's Blender session (the ``addon`` fixture's: the
installed extension), as a notebook's would be the first verb's."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tolerances import LIBRARY_CYCLES_SAME_SEED, SPH_GPU_ORDER

pytestmark = [pytest.mark.gpu]

ROOT = Path(__file__).resolve().parents[2]
SIZE = (48, 36)


def _nibabel(name: str) -> Path:
    import nibabel

    return Path(nibabel.__file__).parent / "tests" / "data" / name


def _pyvista(name: str) -> Path:
    import pyvista

    return Path(pyvista.__file__).parent / "examples" / name


def _swift_snapshot(path: Path, n: int = 3000, seed: int = 5) -> Path:
    """A SWIFT-layout snapshot (PartType0: Coordinates, Masses, SmoothingLengths, Densities)
    of a Plummer-like ball, written with h5py as a simulation's output is laid out."""
    import h5py

    rng = np.random.default_rng(seed)
    positions = rng.normal(0.0, 0.2, (n, 3))
    r = np.linalg.norm(positions, axis=1)
    with h5py.File(path, "w") as f:
        g = f.create_group("PartType0")
        g["Coordinates"] = positions
        g["Masses"] = np.full(n, 1.0 / n)
        g["SmoothingLengths"] = 0.05 + 0.1 * r
        g["Densities"] = np.exp(-(r**2) / 0.08) + 0.01
    return path


@pytest.fixture
def lib(addon):
    """The library, its session this process's installed extension."""
    import volviz

    return volviz


def _cli(*args, home, expect=0):
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(home))
    done = subprocess.run([str(ROOT / "volviz"), *map(str, args)], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == expect, done.stdout[-2000:] + done.stderr[-3000:]
    return done


def _read_exr(addon, path) -> np.ndarray:
    return addon.addon.bridge.image_files.read_image(path)


# -- without Blender ------------------------------------------------------------------------------


BPY_FREE = """
import sys, json
import volviz
vol = volviz.read(sys.argv[1])
tf = volviz.tf("viridis", volume=vol)
arr = volviz.from_array([[[0.0, 1.0]]], voxel_size=0.5)
try:
    volviz.read("no_such_scan.nii")
except volviz.ReadError as err:
    missing = str(err)
import numpy as np
np.save("flow.npy", np.ones((4, 4, 4, 3), np.float32))
flow = volviz.vectors("flow.npy")
lines = volviz.streamlines(flow, [[0.5, 0.5, 0.5]], max_length=1.0)
print(json.dumps({"bpy": "bpy" in sys.modules, "shape": vol.shape, "sum": float(vol.data.sum(dtype="float64")),
                  "range": list(tf.value_range), "arr": arr.shape, "version": volviz.__version__,
                  "missing": missing, "line": round(float(lines[0].length), 9)}))
"""


def test_import_volviz_and_its_bpy_free_verbs_start_no_blender(tmp_path):
    import tomllib

    path = _nibabel("anatomical.nii")
    done = subprocess.run([sys.executable, "-c", BPY_FREE, str(path)], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout.splitlines()[-1])
    assert out["bpy"] is False
    assert out["shape"] == [33, 41, 25] and out["arr"] == [1, 1, 2]
    assert out["version"] == tomllib.loads((ROOT / "blender_manifest.toml").read_text())["version"]
    assert out["missing"] == "no_such_scan.nii: file not found"
    assert out["line"] == 1.0  # a streamline of a vector file, traced without Blender
    import nibabel

    assert out["sum"] == pytest.approx(float(np.asarray(nibabel.load(path).dataobj, dtype=np.float64).sum()), rel=1e-6)


def test_help_version_argument_errors_tf_and_info_start_no_blender(tmp_path):
    home = tmp_path / "never-made"  # a Blender start makes its user folder: none may appear
    assert "usage: volviz" in _cli("--help", home=home).stdout
    assert _cli("--version", home=home).stdout.strip().startswith("volviz ")
    assert "unrecognized arguments" in _cli("preview", "x.vdb", "--out", "x.png", "--bogus", home=home, expect=2).stderr
    assert "usage: volviz render" in _cli("render", "--help", home=home).stdout
    _cli("tf", "viridis", "--out", tmp_path / "tf.json", home=home)
    info = json.loads(_cli("info", _nibabel("anatomical.nii"), "--json", home=home).stdout.splitlines()[-1])
    assert info["grids"][0]["shape"] == [33, 41, 25]
    assert not home.exists()


def test_info_without_blender_reports_what_the_library_reads(tmp_path):
    import volviz

    home = tmp_path / "never-made"
    path = _nibabel("example4d.nii.gz")
    info = json.loads(_cli("info", path, "--json", home=home).stdout.splitlines()[-1])["grids"][0]
    vol = volviz.read(path)
    assert info["shape"] == list(vol.shape)
    assert info["sum"] == vol.stats().sum and info["voxel_size"] == list(vol.voxel_size)
    assert info["time_steps"] == vol.time_steps > 1


# -- through the session --------------------------------------------------------------------------


def test_preview_of_a_vdb_is_the_command_lines_bit_for_bit(lib, addon, tmp_path):
    vdb = tmp_path / "anatomical.vdb"
    home = tmp_path / "cli-home"
    _cli("import-grid", _nibabel("anatomical.nii"), "--out", vdb, home=home)
    exr = tmp_path / "cli.exr"
    _cli("preview", vdb, "--out", exr, "--width", SIZE[0], "--height", SIZE[1], "--mode", "mip", home=home)
    image = lib.preview(vdb, width=SIZE[0], height=SIZE[1], mode="mip")
    assert image.pixels.shape == (SIZE[1], SIZE[0], 4)
    assert image.color_space.startswith("linear")
    assert image.alpha.max() > 0.5  # the volume shows
    np.testing.assert_array_equal(image.pixels, _read_exr(addon, exr))
    png = image._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_preview_of_an_array_matches_the_same_volume_written_and_read(lib, addon, tmp_path):
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (24, 20, 16)), indexing="ij")
    data = np.exp(-4 * sum(a**2 for a in axes)).astype(np.float32)
    vol = lib.from_array(data, voxel_size=0.05, origin=(-0.6, -0.5, -0.4))
    direct = lib.preview(vol, width=SIZE[0], height=SIZE[1], tf=lib.tf("viridis", range=(0, 1)))
    scene = lib.Scene(vol, resolution=SIZE)
    blend = scene.save(tmp_path / "blob.blend")
    vdb = next((tmp_path / "blob_volumes").glob("*.vdb"))
    again = lib.preview(vdb, width=SIZE[0], height=SIZE[1], tf=lib.tf("viridis", range=(0, 1)))
    assert blend.is_file() and direct.alpha.max() > 0.3
    np.testing.assert_array_equal(direct.pixels, again.pixels)


def test_scene_render_and_check_match_the_command_line(lib, addon, tmp_path):
    """An MRI as a user's script makes it: a Scene of the file, saved; Cycles through
    ``Scene.render`` and through ``volviz render`` of the saved file (the same seed), and
    ``Scene.check`` against ``volviz check`` of it."""
    home = tmp_path / "cli-home"
    scene = lib.Scene(resolution=SIZE)
    names = scene.add(_nibabel("anatomical.nii"))
    assert names == ["anatomical"]
    blend = scene.save(tmp_path / "mri.blend")
    frame = scene.render("cycles", spp=8)
    assert frame.pixels.shape == (SIZE[1], SIZE[0], 4) and frame.rgb.max() > 0.02
    exr = tmp_path / "cli.exr"
    _cli("render", blend, "--engine", "cycles", "--spp", 8, "--out", exr, home=home)
    cli_frame = _read_exr(addon, exr)[..., :3]
    np.testing.assert_allclose(frame.rgb, cli_frame, atol=LIBRARY_CYCLES_SAME_SEED)
    report = scene.check(spp=8, runs=3, detect=0, out=tmp_path / "check")
    status = 0 if report["verdict"] == "PASS" else 1
    check = ("check", blend, "--spp", 8, "--runs", 3, "--detect", 0, "--out", tmp_path / "cli-check", "--json")
    cli = json.loads(_cli(*check, home=home, expect=status).stdout.splitlines()[-1])
    assert report["verdict"] == cli["verdict"]
    assert report["relative_difference"] == pytest.approx(cli["relative_difference"], abs=1e-12)


def test_a_saved_scene_moves_with_its_volumes(lib, tmp_path):
    vol = lib.from_array(np.ones((4, 4, 4)), voxel_size=0.1)
    scene = lib.Scene(vol, resolution=SIZE)
    scene.save(tmp_path / "a" / "s.blend")
    (tmp_path / "a").rename(tmp_path / "b")
    reopened = lib.Scene.open(tmp_path / "b" / "s.blend")
    assert reopened.render("preview").alpha.max() > 0.1  # its VDB found beside it
    with pytest.raises(lib.SessionError, match="replaced by a later one"):
        scene.render("preview")


def test_resample_sph_is_the_command_lines(lib, addon, tmp_path):
    """The CPU reference is deterministic: bit for bit. The GPU pass adds float32 with atomics
    in an order the threads choose: within that sum's rounding (``SPH_GPU_ORDER``)."""
    snap = _swift_snapshot(tmp_path / "snap_0001.hdf5")
    read = addon.addon.bridge.vdb_read.read_vdb
    for backend in ("cpu", "gpu"):
        out = tmp_path / f"cli-{backend}.vdb"
        _cli("resample-sph", snap, "--out", out, "--resolution", 24, "--backend", backend, home=tmp_path / "cli-home")
        result = lib.resample_sph(snap, resolution=24, backend=backend)
        cli = read(out, "density")[0]
        np.testing.assert_allclose(result.volume.index_to_world, cli.index_to_world, rtol=1e-15)  # OpenVDB's double
        if backend == "cpu":
            np.testing.assert_array_equal(result.volume.data, cli.data)
        else:
            np.testing.assert_allclose(
                result.volume.data, cli.data, rtol=SPH_GPU_ORDER, atol=SPH_GPU_ORDER * cli.data.max()
            )
        assert abs(result.report["mass_error"]) < 1e-3


def test_resample_fe_of_a_mesh_pyvista_ships(lib, addon, tmp_path):
    mesh = _pyvista("hexbeam.vtk")
    out = tmp_path / "cli.vdb"
    _cli("resample-fe", mesh, "--out", out, "--resolution", 20, home=tmp_path / "cli-home")
    result = lib.resample_fe(mesh, resolution=20)
    cli = addon.addon.bridge.vdb_read.read_vdb(out)[0]
    np.testing.assert_array_equal(result.volume.data, cli.data)
    assert result.report["active_voxels"] > 0


def test_bake_writes_what_the_command_line_writes(lib, addon, tmp_path):
    for k in range(3):
        np.save(tmp_path / f"step_{k:03d}.npy", np.full((4, 5, 6), float(k + 1), np.float32))
    baked = lib.bake(tmp_path / "step_*.npy", tmp_path / "lib")
    _cli("bake", tmp_path / "step_*.npy", "--out", tmp_path / "cli", home=tmp_path / "cli-home")
    assert len(baked["files"]) == 3 and baked["converted"] == [0, 1, 2]
    read = addon.addon.bridge.vdb_read.read_vdb
    for mine in baked["files"]:
        theirs = tmp_path / "cli" / mine.name
        np.testing.assert_array_equal(read(mine)[0].data, read(theirs)[0].data)


# -- refusals --------------------------------------------------------------------------------------


def _cli_error(home, *args) -> str:
    done = _cli(*args, home=home, expect=2)
    return done.stderr.strip().splitlines()[-1].removeprefix("volviz: error: ")


def test_each_refusal_has_its_exception_and_the_command_lines_message(lib, tmp_path):
    home = tmp_path / "cli-home"
    cut = tmp_path / "cut.nii"
    cut.write_bytes(_nibabel("anatomical.nii").read_bytes()[:600])
    with pytest.raises(lib.ReadError) as read_error:
        lib.read(cut)
    assert str(read_error.value) == _cli_error(home, "info", cut)
    snap = _swift_snapshot(tmp_path / "snap.hdf5", n=200)
    with pytest.raises(lib.MemoryLimit) as memory:
        lib.resample_sph(snap, resolution=2000)
    cli = _cli_error(home, "resample-sph", snap, "--out", tmp_path / "x.vdb", "--resolution", 2000)
    assert _free_said(str(memory.value)) == _free_said(cli)  # the free memory differs between two moments
    with pytest.raises(lib.OptionError, match="unknown preset"):
        lib.tf("no_such_preset")
    with pytest.raises(lib.OptionError, match="holds 2 fields"):
        lib.read(_two_fields(tmp_path))
    for error in (lib.ReadError, lib.MemoryLimit, lib.OptionError, lib.SessionError):
        assert issubclass(error, lib.VolVizError)


def _free_said(message: str) -> str:
    return re.sub(r"only [\d.]+ GiB", "only N GiB", message)


def _two_fields(folder: Path) -> Path:
    path = folder / "two.npz"
    np.savez(path, a=np.ones((3, 3, 3)), b=np.zeros((3, 3, 3)))
    return path


def test_the_session_stays_usable_and_the_scene_unchanged_after_bad_input(lib, tmp_path):
    scene = lib.Scene(lib.from_array(np.ones((4, 4, 4)), voxel_size=0.1), resolution=SIZE)
    before = repr(scene)
    bad = tmp_path / "bad.nii"
    bad.write_bytes(b"not a nifti file at all" * 20)
    with pytest.raises(lib.ReadError):
        scene.add(bad)
    with pytest.raises(lib.VolVizError):
        lib.from_array(np.array([[[np.nan]]]))
    assert repr(scene) == before
    assert scene.render("preview").alpha.max() > 0.1


def test_an_interrupted_resample_leaves_nothing_and_the_next_one_runs(lib, addon, tmp_path, monkeypatch):
    """Ctrl-C (a notebook's stop) in the middle of a resample: KeyboardInterrupt reaches the
    caller, nothing is left, and the same call then runs to its end."""
    snap = _swift_snapshot(tmp_path / "snap.hdf5", n=500)
    bars = addon.api.notebook_progress.TqdmBar
    calls = {"n": 0}
    update = bars.update

    def interrupting(self, done):
        calls["n"] += 1
        if calls["n"] == 1:
            raise KeyboardInterrupt
        update(self, done)

    monkeypatch.setattr(bars, "update", interrupting)
    with pytest.raises(KeyboardInterrupt):
        lib.resample_sph(snap, resolution=16)
    monkeypatch.setattr(bars, "update", update)
    assert list(tmp_path.iterdir()) == [snap]
    assert lib.resample_sph(snap, resolution=16).volume.data.sum() > 0


def test_an_orbit_renders_as_the_command_line_renders_its_frames_and_film(lib, addon, tmp_path):
    """A turntable keyed from Python, its frames rendered by ``Scene.render(frames=..., out=...)``
    and by ``volviz render --frames`` of the saved scene: the same PNGs (the VolViz engine is
    deterministic); the film encodes the same frames."""
    axes = np.meshgrid(*(np.linspace(-1, 1, n) for n in (20, 12, 8)), indexing="ij")
    vol = lib.from_array(np.exp(-3 * sum(a**2 for a in axes)), voxel_size=0.05)
    scene = lib.Scene(vol, resolution=SIZE)
    scene.orbit(90, frames=(1, 3))
    blend = scene.save(tmp_path / "turn.blend")
    mine = scene.render("preview", frames=range(1, 4), out=tmp_path / "lib" / "f_####.png")
    assert [p.name for p in mine] == ["f_0001.png", "f_0002.png", "f_0003.png"]
    _cli("render", blend, "--engine", "preview", "--frames", "1-3", "--out", tmp_path / "cli" / "f_####.png",
         home=tmp_path / "cli-home")  # fmt: skip
    read = addon.addon.bridge.image_files.read_image
    frames = [read(p) for p in mine]
    for path, frame in zip(mine, frames, strict=True):
        np.testing.assert_array_equal(frame, read(tmp_path / "cli" / path.name))
    assert np.abs(frames[0] - frames[2]).max() > 0.05  # the camera turned
    film = scene.render("preview", frames=range(1, 4), out=tmp_path / "turn.mp4")
    assert film == [tmp_path / "turn.mp4"] and film[0].stat().st_size > 1000


def test_scene_frame_places_the_camera_as_asked_and_camera_reads_it_back(lib):
    """frame(direction, fov) looks along -direction with that lens, the next frame keeps the
    lens; the camera read back is the one set (not the depsgraph's previous evaluation)."""
    scene = lib.Scene(lib.from_array(np.ones((8, 8, 8)), voxel_size=0.1), resolution=SIZE)
    direction = np.array([0.2, 0.0, 1.0])
    scene.frame(direction=direction, fov=30)
    camera = scene.camera
    np.testing.assert_allclose(camera.camera_to_world[:3, 2], direction / np.linalg.norm(direction), atol=1e-6)
    assert np.degrees(camera.fov_x) == pytest.approx(30.0, abs=1e-4)
    assert (camera.width, camera.height) == SIZE
    scene.frame(direction=(1.0, -1.0, 0.3))
    assert np.degrees(scene.camera.fov_x) == pytest.approx(30.0, abs=1e-4)


def test_vectors_streamlines_and_probes_from_python(lib, addon, tmp_path):
    """A NumPy vector file read as a vector bpy-free, its streamlines on the CPU (a rotation's
    circles) and on the GPU (the CPU's within float32), the same from its saved VDB, probes
    and a profile of its magnitude equal to the field."""
    from tolerances import PROBE_EXACT, STREAMLINE_GPU_VS_CPU_VOXELS

    n, h = 33, 1.0 / 32
    axis = np.arange(n) * h - 0.5
    x, y, z = np.meshgrid(axis, axis, axis, indexing="ij")
    np.save(tmp_path / "spin.npy", np.stack([-y, x, np.zeros_like(z)], axis=-1).astype(np.float32))
    flow = lib.vectors(lib.read(tmp_path / "spin.npy", voxel_size=h))
    assert flow.field_name == "spin" and flow.shape == (n, n, n)
    centre = flow.index_to_world[:3, 3] + 0.5  # the rotation's axis through the box's middle
    seeds = centre + [[0.1, 0.0, 0.0], [0.3, 0.0, 0.1]]
    cpu = lib.streamlines(flow, seeds, tolerance=1e-8, max_length=1.0)
    for line in cpu:
        radius = np.hypot(line.points[:, 0] - centre[0], line.points[:, 1] - centre[1])
        assert line.end == "length" and np.ptp(radius) < 1e-6
    gpu = lib.streamlines(flow, seeds, max_length=1.0, fixed=True, step=0.5 * h, backend="gpu")
    reference = lib.streamlines(flow, seeds, max_length=1.0, fixed=True, step=0.5 * h)
    for a, b in zip(gpu, reference, strict=True):
        m = min(len(a.points), len(b.points))
        assert np.abs(a.points[:m] - b.points[:m]).max() / h < STREAMLINE_GPU_VS_CPU_VOXELS
    magnitude = lib.read(tmp_path / "spin.npy", voxel_size=h)
    values = lib.probe(magnitude, [centre + [0.25, 0.0, 0.0]])  # |v| = the distance from the axis
    assert abs(values[0] - 0.25) < PROBE_EXACT
    line = lib.profile(magnitude, centre, centre + [0.375, 0.0, 0.0], samples=4)  # on vertices: exact
    np.testing.assert_allclose(line.values, [0.0, 0.125, 0.25, 0.375], atol=PROBE_EXACT)
