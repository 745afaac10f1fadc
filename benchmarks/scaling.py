"""How cost grows with size: time and peak memory of each stage against its size on log-log
axes with the fitted slope, the peer beside it where one runs, and what happens past this
machine's memory.

    .venv/bin/python benchmarks/scaling.py [--stages preview sph fe bake] [--repeats 3]
        [--preview-sizes 128 256 512 1024] [--preview-images 512 1024]
        [--sph-particles 10000 100000 1000000 10000000] [--sph-grid 256]
        [--sph-grids 128 256 512] [--sph-grid-particles 1000000]
        [--fe-cells 10000 100000 1000000 2000000] [--fe-grid 128]
        [--bake-steps 10 50 200] [--bake-grid 64] [--past-memory-stages STAGE ...]
        [--past-memory-edges both] [--out out/bench-scaling]
        [--smoke]

Every point runs in a fresh process (the installed add-on in bpy), so its peak memory is its
own: ``peak`` is the process's high-water resident set (VmHWM, reset once bpy, the add-on and
the GPU are started) less what it held then (``base``), input read included (a user's data
must be in memory). Its time is the minimum, median and maximum of ``--repeats`` runs after an
untimed one. The peer runs as that process's own child under ``peak_memory.py``, which
reports its own peak:

* preview: one composite frame (2 samples per voxel, the default) of three Gaussian blobs
  at n^3 at 512^2 and 1024^2, the volume fitted to the GPU's budget as the add-on does (past
  it, 16 bits a voxel, then halved: the level is in the table); VTK's
  vtkFixedPointVolumeRayCastMapper on the same volume, camera and sample distance.
* sph: plan + GPU deposit at the default settings, then the VDB written; the clumpy
  particles of ``sph_benchmark.py`` (h from 32 neighbours); Sarracen's 3D interpolation.
* fe: plan + GPU scan conversion of jittered hexahedra, then the VDB written;
  VTK's vtkProbeFilter on the same mesh and voxel centres.
* bake: ``import_series.bake_series`` of k steps of a --bake-grid^3 grid (.npy) to
  VDBs, playback cache not involved; no peer bakes a series to OpenVDB here.

Past memory: each stage is asked for a size this machine cannot hold, and the table says
what it answered (a refusal before allocating: the process's peak did not grow) and in how
long. The slopes are least-squares fits of log(time) and log(peak) against log(size) over
the points whose time is at least 0.05 s (smaller ones are start-up bound). Writes
``scaling.md``, ``scaling.json`` and ``scaling_STAGE.png`` to --out.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import harness
import numpy as np

HERE, ROOT = harness.HERE, harness.ROOT
MIB = 1 << 20
# One point a stage at tiny sizes; one stage asked past memory, at the voxel limit's edge alone.
SMOKE = {
    "repeats": 1,
    "preview_sizes": [16],
    "preview_images": [32],
    "sph_particles": [2000],
    "sph_grid": 16,
    "sph_grids": [],
    "fe_cells": [216],
    "fe_grid": 16,
    "bake_steps": [2],
    "bake_grid": 8,
    "past_memory_stages": ["sph"],
    "past_memory_edges": "limit",
}


def _status_kb(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"no {field} in /proc/self/status")


def _reset_peak() -> int:
    """Reset this process's peak resident set to what it holds now (clear_refs 5); the bytes
    it holds. (``getrusage``'s ru_maxrss would keep the high-water mark of the process that
    started this one, from before its exec.)"""
    Path("/proc/self/clear_refs").write_text("5")
    return _status_kb("VmRSS") * 1024


def _peak_bytes() -> int:
    return _status_kb("VmHWM") * 1024


def run_peer(command: list) -> tuple[str, float]:
    """Run a peer's script (``[python, script, args...]``) under ``peak_memory.py``: (its
    stdout, its own peak resident set in MB)."""
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        report = Path(folder) / "peak.json"
        wrapped = [command[0], str(HERE / "peak_memory.py"), str(report), *command[1:]]
        done = subprocess.run(wrapped, capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"peer {Path(command[1]).name} exited {done.returncode}: {done.stderr[-500:]}")
        return done.stdout, json.loads(report.read_text())["peak_mb"]


def _spread(walls) -> dict:
    return {"min": float(np.min(walls)), "median": float(np.median(walls)), "max": float(np.max(walls))}


def _timed_runs(work, repeats: int):
    """(walls of ``repeats`` runs after an untimed one, last result)."""
    result = work()
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        result = work()
        walls.append(time.perf_counter() - t)
    return walls, result


# --- the inputs (made by the parent, once, into --out) -----------------------------------


def separable_blobs(n: int) -> np.ndarray:
    """Three Gaussian blobs (those of ``analytic_fields.gaussian_blobs``) at n^3 in float32,
    built from separable factors: n^3 x 4 bytes and one temporary, not n^3 points."""
    axis = np.linspace(-1.0, 1.0, n, dtype=np.float64) * (1.0 - 1.0 / n)
    blobs = (((-0.3, -0.2, 0.0), 0.28, 1.0), ((0.35, 0.1, 0.15), 0.2, 0.8), ((0.0, 0.3, -0.35), 0.15, 0.6))
    field = np.zeros((n, n, n), dtype=np.float32)
    for centre, sigma, amplitude in blobs:
        gx, gy, gz = (np.exp(-((axis - c) ** 2) / (2 * sigma**2)).astype(np.float32) for c in centre)
        field += (amplitude * gx)[:, None, None] * gy[None, :, None] * gz[None, None, :]
    return field


def preview_input(out: Path, n: int) -> Path:
    path = out / f"blobs_{n}.npy"
    if not path.is_file():
        np.save(path, separable_blobs(n))
    return path


def particle_input(out: Path, count: int) -> Path:
    from sph_benchmark import clumpy_particles

    path = out / f"clumpy_{count}.npz"
    if not path.is_file():
        pos, h, m = clumpy_particles(count)
        np.savez(path, pos=pos, h=h, m=m)
    return path


def mesh_input(out: Path, cells: int) -> Path:
    import meshio
    from fe_benchmark import smooth

    from fe_meshes import jittered_hexes

    side = max(2, round(cells ** (1 / 3)))
    path = out / f"hexes_{side}.vtu"
    if not path.is_file():
        points, hexes = jittered_hexes(n=side, jitter=0.25, seed=11)
        meshio.write(path, meshio.Mesh(points, [("hexahedron", hexes)], point_data={"f": smooth(points)}))
    return path


def bake_input(out: Path, steps: int, n: int) -> Path:
    folder = out / f"series_{n}_{steps}"
    if not (folder / f"step_{steps - 1:04d}.npy").is_file():
        folder.mkdir(parents=True, exist_ok=True)
        base = separable_blobs(n)
        for k in range(steps):
            np.save(folder / f"step_{k:04d}.npy", np.roll(base, k, axis=0))
    return folder / "step_0000.npy"


# --- one point, in its own process -------------------------------------------------------


def run_point(spec: dict) -> dict:
    addon = harness.open_addon()
    addon.gpu_shaders.gpu_context.init_gpu()
    base = _reset_peak()
    stage = spec["stage"]
    result = {"stage": stage, **{k: v for k, v in spec.items() if k not in ("stage", "out")}}
    try:
        result.update(_POINTS[stage](addon, spec))
    except Exception as err:  # a refusal (VolVizError) or a failure: reported, with its peak
        result["error"] = f"{type(err).__name__}: {err}"
    result["base_mb"] = base / MIB
    result["peak_mb"] = (_peak_bytes() - base) / MIB
    return result


def _preview_point(addon, spec) -> dict:
    from preview_benchmark import vtk_peer_command

    from volviz.core import camera
    from volviz.core import transfer_function as tfm
    from volviz.core.preview_settings import PreviewSettings
    from volviz.core.volume import Volume, affine_from_voxel_size

    raymarch = addon.gpu_shaders.raymarch
    n = spec["size"]
    if spec.get("refusal"):
        return _refused_grid_file(addon, spec)
    data = np.load(spec["input"])
    voxel = 2.0 / n
    volume = Volume(data, affine_from_voxel_size(voxel, (-1.0 + 0.5 * voxel,) * 3))
    tf = tfm.from_relative((0.0, 1.0), tfm.COOL_TO_WARM, ((0.0, 0.0), (0.1, 0.0), (1.0, 1.0)), 8.0)
    t = time.perf_counter()
    fitted, level, precision = addon.gpu_shaders.volume_fit.fit_with_precision(volume)
    resources = raymarch.VolumeResources.create(fitted, tf, precision)
    upload = time.perf_counter() - t
    fov = math.radians(40.0)
    out = {"level": level, "precision": precision, "upload_s": upload}
    for image in spec["images"]:
        cam = camera.frame_points(volume.world_corners(), image, image, fov_x=fov)
        frame = lambda cam=cam: raymarch.render_offscreen(resources, cam, PreviewSettings())  # noqa: E731
        walls, _ = _timed_runs(frame, spec["repeats"])
        out[f"seconds_{image}"] = _spread(walls)
    if spec.get("peer"):
        cam = camera.frame_points(volume.world_corners(), spec["images"][0], spec["images"][0], fov_x=fov)
        peer_dir = Path(spec["out"]) / f"vtk_{n}"
        peer_dir.mkdir(exist_ok=True)
        command = vtk_peer_command(
            volume, tf, cam, fov, spec["repeats"], peer_dir, "scaling", [["fixed_point", "composite"]]
        )
        text, out["peer_peak_mb"] = run_peer(command)
        peer = json.loads(text.strip().splitlines()[-1]).get("fixed_point:composite", {})
        if "seconds" in peer:
            out["peer_s"] = peer["seconds"]
        else:
            out["peer_error"] = peer.get("error", "VTK did not run")
    return out


def _huge_header(header: Path, n: int) -> Path:
    """A NRRD header asking for n^3 float32 voxels over a 1 KiB data file."""
    (header.parent / "huge.raw").write_bytes(bytes(1024))
    header.write_text(
        f"NRRD0004\ntype: float\ndimension: 3\nsizes: {n} {n} {n}\nencoding: raw\nendian: little\ndata file: huge.raw\n"
    )
    return header


def _refused_grid_file(addon, spec) -> dict:
    """What import-grid's reader answers for a header asking for spec['size']^3 voxels."""
    header = _huge_header(Path(spec["out"]) / "huge.nhdr", spec["size"])
    return _refused(addon.core, lambda: addon.core.readers.read_grid(header))


def _sph_point(addon, spec) -> dict:
    core = addon.core
    if spec.get("refusal"):
        return _refused(core, lambda: core.sph_grid.make_grid((0, 0, 0), (1, 1, 1), resolution=spec["grid"]))
    data = np.load(spec["input"])
    particles = core.particles.Particles(data["pos"], data["m"], data["h"])
    lo, hi = core.sph_grid.support_bounds(particles)
    side = float((hi - lo).max())
    grid = core.sph_grid.make_grid(lo, lo + side, resolution=spec["grid"])
    settings = core.sph_deposit.DepositSettings()

    def resample():
        plan = core.sph_deposit.plan_deposit(particles, grid, ["density"], settings)
        return addon.gpu_shaders.sph_deposit.resample_gpu(plan)[0]["density"]

    walls, density = _timed_runs(resample, spec["repeats"])
    volume = core.volume.Volume(density, grid.index_to_world)
    addon.addon.bridge.vdb_write.write_vdb(Path(spec["out"]) / "sph_point.vdb", [volume])
    out = {"seconds": _spread(walls)}
    if spec.get("peer"):
        prefix = str(Path(spec["out"]) / f"sarracen_{spec['particles']}_{spec['grid']}")
        args = [spec["input"], prefix, str(spec["grid"]), *map(str, lo), str(side), "--repeats", str(spec["repeats"])]
        _text, out["peer_peak_mb"] = run_peer([sys.executable, str(HERE / "sarracen_peer.py"), *args])
        out["peer_s"] = json.loads(Path(prefix + ".json").read_text())["wall"]
    return out


def _fe_point(addon, spec) -> dict:
    core = addon.core
    if spec.get("refusal"):
        return _refused(core, lambda: core.sph_grid.make_grid((0, 0, 0), (1, 1, 1), resolution=spec["grid"]))
    mesh = core.fe_files.read_fe_mesh(spec["input"])
    grid = core.sph_grid.make_grid(np.zeros(3), np.ones(3), resolution=spec["grid"])

    def scan():
        return addon.gpu_shaders.scan_convert.scan_convert_gpu(core.scan_convert.plan_scan(mesh, grid, ["f"]))

    walls, (grids, active, _report) = _timed_runs(scan, spec["repeats"])
    volume = core.volume.Volume(grids["f"], grid.index_to_world, active=active, zeros_inside=True)
    addon.addon.bridge.vdb_write.write_vdb(Path(spec["out"]) / "fe_point.vdb", [volume])
    out = {"seconds": _spread(walls), "cells": int(mesh.cell_count)}
    if spec.get("peer"):
        prefix = str(Path(spec["out"]) / f"vtk_probe_{spec['cells']}")
        args = [spec["input"], prefix, *map(str, grid.origin), str(grid.spacing[0]), *map(str, grid.shape)]
        _text, out["peer_peak_mb"] = run_peer(
            [sys.executable, str(HERE / "vtk_fe_peer.py"), *args, "--repeats", str(spec["repeats"])]
        )
        out["peer_s"] = json.loads(Path(prefix + ".json").read_text())["wall"]
    return out


def _bake_point(addon, spec) -> dict:
    import shutil

    if spec.get("refusal"):  # a series whose steps' headers each ask for grid^3 voxels
        folder = Path(spec["out"]) / "huge_series"
        folder.mkdir(exist_ok=True)
        for k in range(2):
            _huge_header(folder / f"huge_{k:04d}.nhdr", spec["grid"])
        work = lambda: addon.addon.bridge.import_series.bake_series(folder / "huge_0000.nhdr", folder / "baked")  # noqa: E731
        return _refused(addon.core, work)
    target = Path(spec["out"]) / f"baked_{spec['steps']}"

    def bake():
        shutil.rmtree(target, ignore_errors=True)  # every run converts every step
        return addon.addon.bridge.import_series.bake_series(spec["input"], target)

    walls, result = _timed_runs(bake, max(1, spec["repeats"] - 1) if spec["steps"] > 50 else spec["repeats"])
    return {"seconds": _spread(walls), "files": len(result.files)}


def _refused(core, work) -> dict:
    t = time.perf_counter()
    try:
        work()
    except core.errors.VolVizError as err:
        return {"refused": str(err), "refusal_s": time.perf_counter() - t}
    return {"refused": "", "refusal_s": time.perf_counter() - t}


_POINTS = {"preview": _preview_point, "sph": _sph_point, "fe": _fe_point, "bake": _bake_point}


# --- the sweep (the parent) --------------------------------------------------------------


def past_memory_edges(which: str = "both") -> list[int]:
    """Cube edges this machine cannot hold as float32: one past the available memory (1.25x)
    but under the voxel limit where there is such an edge, and one past the voxel limit
    (``which``: "both", or "limit" for the last alone)."""
    harness.source_tree()
    from volviz.core.memory_budget import available_memory_bytes
    from volviz.core.readers.input_checks import MAX_VOXELS

    over_memory = math.ceil((1.25 * available_memory_bytes() / 4) ** (1 / 3))
    over_limit = math.ceil(MAX_VOXELS ** (1 / 3)) * 2
    return [over_limit] if which == "limit" else sorted({min(over_memory, over_limit), over_limit})


def _points(args) -> list[dict]:
    out = str(args.out)
    common = {"repeats": args.repeats, "out": out}
    with_vtk, with_sarracen = harness.peer_installed("vtk"), harness.peer_installed("sarracen")
    edges = past_memory_edges(args.past_memory_edges)
    past = args.stages if args.past_memory_stages is None else args.past_memory_stages
    points = []
    if "preview" in args.stages:
        for n in args.preview_sizes:
            spec = {"stage": "preview", "size": n, "images": args.preview_images, "peer": with_vtk}
            points.append({**spec, **common, "input": str(preview_input(args.out, n)), "x": n})
        points += [
            {"stage": "preview", "size": n, "refusal": True, **common, "x": n} for n in edges if "preview" in past
        ]
    if "sph" in args.stages:
        for count in args.sph_particles:
            spec = {"stage": "sph", "curve": f"particles at {args.sph_grid}^3", "particles": count}
            points.append({**spec, "grid": args.sph_grid, "peer": with_sarracen, **common, "x": count})
        for n in args.sph_grids:
            spec = {"stage": "sph", "curve": f"grid at {args.sph_grid_particles} particles", "grid": n}
            points.append({**spec, "particles": args.sph_grid_particles, "peer": with_sarracen, **common, "x": n})
        for point in points:
            if point["stage"] == "sph":
                point["input"] = str(particle_input(args.out, point["particles"]))
        points += [{"stage": "sph", "grid": n, "refusal": True, **common, "x": n} for n in edges if "sph" in past]
    if "fe" in args.stages:
        for cells in args.fe_cells:
            spec = {"stage": "fe", "cells": cells, "grid": args.fe_grid, "peer": with_vtk}
            points.append({**spec, **common, "input": str(mesh_input(args.out, cells)), "x": cells})
        points += [{"stage": "fe", "grid": n, "refusal": True, **common, "x": n} for n in edges if "fe" in past]
    if "bake" in args.stages:
        for steps in args.bake_steps:
            spec = {"stage": "bake", "steps": steps, "grid": args.bake_grid}
            points.append({**spec, **common, "input": str(bake_input(args.out, steps, args.bake_grid)), "x": steps})
        points += [{"stage": "bake", "grid": n, "refusal": True, **common, "x": n} for n in edges if "bake" in past]
    return points


def _run_child(spec: dict) -> dict:
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--point", json.dumps(spec)],
        capture_output=True,
        text=True,
        env=dict(os.environ),
    )
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        return {**spec, "error": f"exit {done.returncode}: {done.stderr[-500:]}"}
    return json.loads(lines[-1])


def _time_of(r: dict) -> float | None:
    if "seconds" in r:
        return r["seconds"]["min"]
    key = next((k for k in r if k.startswith("seconds_")), None)
    return r[key]["min"] if key else None


def slope(xs, ys) -> float | None:
    """Least-squares slope of log(y) against log(x) (None under two points)."""
    pairs = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None and y > 0]
    if len(pairs) < 2:
        return None
    lx, ly = np.log([p[0] for p in pairs]), np.log([p[1] for p in pairs])
    return float(np.polyfit(lx, ly, 1)[0])


def _curves(results) -> dict:
    """(stage, curve name) -> its measured points (no refusals), in order of size."""
    curves = {}
    for r in results:
        if r.get("refusal") or "error" in r:
            continue
        if r["stage"] == "preview":
            for key in (k for k in r if k.startswith("seconds_")):
                curves.setdefault(("preview", f"{key[8:]}^2 image"), []).append((r, r[key]))
        else:
            curves.setdefault((r["stage"], r.get("curve", r["stage"])), []).append((r, r["seconds"]))
    return curves


def table(results) -> str:
    columns = ["stage", "curve", "size", "VolViz s (min / median / max)", "peak MB", "peer s", "peer peak MB"]
    lines = [harness.table_header([*columns, "peer / VolViz"])]
    for (stage, curve), pts in _curves(results).items():
        for r, sec in pts:
            size = f"{r['x']:,}" + ("^3" if stage == "preview" or "grid at" in curve else "")
            if stage == "preview":
                size += f" (level {r['level']}, {r['precision']})"
            peer = r.get("peer_s")
            image_peer = stage != "preview" or curve.startswith(f"{r['images'][0]}^2")
            peer_cells = (
                [f"{peer:.3f}", f"{r.get('peer_peak_mb', 0):.0f}", f"{peer / sec['min']:.2f}x"]
                if peer and image_peer
                else ["-", "-", "-"]
            )
            times = f"{sec['min']:.3f} / {sec['median']:.3f} / {sec['max']:.3f}"
            lines.append(harness.table_row([stage, curve, size, times, f"{r['peak_mb']:.0f}", *peer_cells]))
    lines += ["", harness.table_header(["stage", "curve", "time slope", "peak-memory slope", "peer time slope"])]
    for (stage, curve), pts in _curves(results).items():
        kept = [(r, s) for r, s in pts if s["min"] >= 0.05]
        xs = [r["x"] for r, _ in kept]
        peers = [r.get("peer_s") for r, _ in kept]
        fmt = lambda v: f"{v:.2f}" if v is not None else "-"  # noqa: E731
        time_slope = slope(xs, [s["min"] for _, s in kept])
        memory_slope = slope(xs, [max(r["peak_mb"], 1e-3) for r, _ in kept])
        peer_slope = slope(xs, peers) if stage != "preview" or curve.startswith("512^2") else None
        lines.append(harness.table_row([stage, curve, fmt(time_slope), fmt(memory_slope), fmt(peer_slope)]))
    lines += ["", harness.table_header(["stage", "asked for", "answer", "in s", "peak MB"])]
    for r in results:
        if r.get("refusal"):
            answer = r.get("refused") or r.get("error") or "(accepted: no refusal)"
            cells = [r["stage"], f"{r['x']}^3", answer, f"{r.get('refusal_s', 0):.3f}", f"{r['peak_mb']:.0f}"]
            lines.append(harness.table_row(cells))
    failed = [r for r in results if "error" in r and not r.get("refusal")]
    for r in failed:
        lines.append(f"\nfailed: {r['stage']} {r['x']}: {r['error']}")
    return "\n".join(lines)


PEERS = {"preview": "VTK fixed-point ray cast", "sph": "Sarracen", "fe": "VTK probe filter"}


def plot(results, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    units = {"preview": "volume edge (voxels)", "fe": "cells", "bake": "steps"}
    curves = _curves(results)
    for stage in dict.fromkeys(s for s, _ in curves):
        fig, (ax_t, ax_m) = plt.subplots(1, 2, figsize=(8.0, 3.2), dpi=80)
        for (s, curve), pts in curves.items():
            if s != stage:
                continue
            xs = [r["x"] for r, _ in pts]
            ts = [sec["min"] for _, sec in pts]
            k = slope([x for x, t in zip(xs, ts, strict=True) if t >= 0.05], [t for t in ts if t >= 0.05])
            ax_t.loglog(xs, ts, "o-", label=f"VolViz, {curve}" + (f" (slope {k:.2f})" if k else ""))
            peers = [(r["x"], r["peer_s"]) for r, _ in pts if r.get("peer_s")]
            if peers and (stage != "preview" or curve.startswith("512^2")):
                kp = slope(*zip(*peers, strict=True))
                label = f"{PEERS[stage]}, {curve}" + (f" (slope {kp:.2f})" if kp else "")
                ax_t.loglog(*zip(*peers, strict=True), "s--", label=label)
            ax_m.loglog(xs, [max(r["peak_mb"], 1.0) for r, _ in pts], "o-", label=curve)
        unit = units.get(stage, "size")
        ax_t.set(xlabel=unit if stage != "sph" else "particles or grid edge", ylabel="seconds", title=f"{stage}: time")
        ax_m.set(xlabel=unit if stage != "sph" else "particles or grid edge", ylabel="peak MB", title="peak memory")
        ax_t.legend(fontsize=6)
        ax_m.legend(fontsize=6)
        fig.tight_layout()
        path = out / f"scaling_{stage}.png"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--point", default=None, help=argparse.SUPPRESS)  # one point, in this process
    parser.add_argument("--stages", nargs="+", default=["preview", "sph", "fe", "bake"], choices=list(_POINTS))
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--preview-sizes", type=int, nargs="+", default=[128, 256, 512, 1024])
    parser.add_argument("--preview-images", type=int, nargs="+", default=[512, 1024])
    parser.add_argument("--sph-particles", type=int, nargs="+", default=[10_000, 100_000, 1_000_000, 10_000_000])
    parser.add_argument("--sph-grid", type=int, default=256)
    parser.add_argument("--sph-grids", type=int, nargs="*", default=[128, 256, 512])
    parser.add_argument("--sph-grid-particles", type=int, default=1_000_000)
    parser.add_argument("--fe-cells", type=int, nargs="+", default=[10_000, 100_000, 1_000_000, 2_000_000])
    parser.add_argument("--fe-grid", type=int, default=128)
    parser.add_argument("--bake-steps", type=int, nargs="+", default=[10, 50, 200])
    parser.add_argument("--bake-grid", type=int, default=64)
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "bench-scaling")
    parser.add_argument("--report-only", action="store_true", help="the table and plots of --out's scaling.json")
    parser.add_argument(
        "--past-memory-stages", nargs="*", default=None, choices=list(_POINTS), help="asked past memory (--stages)"
    )
    parser.add_argument(
        "--past-memory-edges", choices=["both", "limit"], default="both", help="the sizes asked (past_memory_edges)"
    )
    args = harness.parse_args(parser, SMOKE, argv)
    if args.point is not None:
        print(json.dumps(run_point(json.loads(args.point))), flush=True)
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    results = json.loads((args.out / "scaling.json").read_text()) if args.report_only else []
    for spec in [] if args.report_only else _points(args):
        t = time.perf_counter()
        results.append(_run_child(spec))
        shown = {k: v for k, v in results[-1].items() if k not in ("out", "input")}
        print(f"[{time.perf_counter() - t:.0f} s] {json.dumps(shown)}", flush=True)
        (args.out / "scaling.json").write_text(json.dumps(results, indent=1))
    text = table(results)
    print(text)
    (args.out / "scaling.md").write_text(text + "\n")
    for path in plot(results, args.out):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
