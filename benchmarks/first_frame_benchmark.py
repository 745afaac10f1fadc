"""Time from a grid file to the first rendered image, as a user gets it from the command
line (each step a fresh process, Blender's start included), beside VTK doing the same
in one script (read the array, ray-cast it offscreen, write a PNG).

VolViz: ``import-grid FILE --blend`` (read, classify, write the VDB, the render-ready
scene), then ``render --engine preview`` (the GPU ray-marcher) and ``render --engine
cycles`` at the same size. VTK: vtkFixedPointVolumeRayCastMapper (its fastest mapper on
this machine, docs/benchmarks.md), composite, same size.

Usage: .venv/bin/python benchmarks/first_frame_benchmark.py [--size 256] [--width 480 --height 270] [--spp 16]
       [--repeats 2] [--smoke]
Prints a markdown table (min of --repeats runs).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT
# VTK's side: one process (its Python start, the read, the ray cast, the PNG), timed whole.
VTK_PEER = harness.HERE / "vtk_first_frame_peer.py"
SMOKE = {"size": 16, "width": 32, "height": 18, "spp": 1, "repeats": 1}

# The same two steps inside one Blender session, as a user of the UI has it open already:
# the import operator's work (read, classify, write the VDB, objects, the render-ready scene)
# and the first frame, preview and Cycles; session start and GPU start not timed.
IN_SESSION_SCRIPT = """
import json, time
addon.gpu_shaders.gpu_context.init_gpu()
grid, out, width, height, spp = argv[0], argv[1], int(argv[2]), int(argv[3]), int(argv[4])
times = {}
for engine in ("preview", "cycles"):
    scene = addon.addon.bridge.scene_setup.reset_to_empty_scene()
    scene.render.resolution_x, scene.render.resolution_y = width, height
    t = time.perf_counter()
    bridge = addon.addon.bridge
    bridge.import_grid.import_grid(grid, f"{out}/{engine}.vdb", voxel_size=0.01, collection=scene.collection)
    addon.addon.bridge.scene_setup.render_ready(scene)
    times[f"import_{engine}"] = time.perf_counter() - t
    t = time.perf_counter()
    addon.addon.bridge.render_check.render_engine(scene, engine, spp)
    times[engine] = time.perf_counter() - t
print(json.dumps(times))
"""


def _blobs(n: int) -> np.ndarray:
    x, y, z = np.meshgrid(*(np.linspace(-1, 1, n, dtype=np.float32),) * 3, indexing="ij", sparse=True)
    grid = np.zeros((n, n, n), np.float32)
    for cx, cy, cz, s in ((-0.3, -0.2, 0.1, 0.25), (0.35, 0.1, -0.2, 0.2), (0.0, 0.4, 0.3, 0.15)):
        grid += np.exp(-((x - cx) ** 2 + (y - cy) ** 2 + (z - cz) ** 2) / (2 * s * s))
    return grid


def _timed(command: list) -> float:
    t = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True)
    return time.perf_counter() - t


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=270)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=2)
    args = harness.parse_args(parser, SMOKE, argv)
    with_vtk = harness.peer_installed("vtk")
    volviz = [str(ROOT / "volviz")]
    size = ["--resolution", str(args.width), str(args.height)]
    with tempfile.TemporaryDirectory(prefix="volviz-first-frame-") as tmp:
        tmp = Path(tmp)
        grid, blend = str(tmp / "grid.npy"), str(tmp / "grid.blend")
        np.save(grid, _blobs(args.size))
        subprocess.run([*volviz, "info", grid], check=True, capture_output=True)  # build once
        rows = {"import-grid --blend": [], "render --engine preview": [], "render --engine cycles": []}
        rows.update({"VTK": []} if with_vtk else {})
        session = {"import": [], "preview": [], "cycles": []}
        for _ in range(args.repeats):
            import_grid = [
                "import-grid",
                grid,
                "--out",
                str(tmp / "grid.vdb"),
                "--voxel-size",
                "0.01",
                "--blend",
                blend,
            ]
            rows["import-grid --blend"].append(_timed([*volviz, *import_grid]))
            preview = ["render", blend, "--engine", "preview", *size, "--out", str(tmp / "preview.png")]
            rows["render --engine preview"].append(_timed([*volviz, *preview]))
            cycles = [
                "render",
                blend,
                "--engine",
                "cycles",
                "--spp",
                str(args.spp),
                *size,
                "--out",
                str(tmp / "cycles.png"),
            ]
            rows["render --engine cycles"].append(_timed([*volviz, *cycles]))
            measured = harness.run_session(IN_SESSION_SCRIPT, grid, tmp, args.width, args.height, args.spp)
            session["import"].append(min(measured["import_preview"], measured["import_cycles"]))
            session["preview"].append(measured["preview"])
            session["cycles"].append(measured["cycles"])
            if with_vtk:
                vtk = [sys.executable, str(VTK_PEER), grid, str(args.width), str(args.height), str(tmp / "vtk.png")]
                rows["VTK"].append(_timed(vtk))
    best = {name: min(times) for name, times in rows.items()}
    preview_total = best["import-grid --blend"] + best["render --engine preview"]
    cycles_total = best["import-grid --blend"] + best["render --engine cycles"]
    inside = {name: min(times) for name, times in session.items()}
    inside_preview = inside["import"] + inside["preview"]
    table = [[name, f"{seconds:.2f}"] for name, seconds in best.items()]
    table += [
        ["VolViz to the first preview image (import + render)", f"{preview_total:.2f}"],
        [f"VolViz to the first Cycles F12 image, {args.spp} spp (import + render)", f"{cycles_total:.2f}"],
        ["in an open Blender: import (read, VDB, objects, camera, look)", f"{inside['import']:.2f}"],
        ["in an open Blender: import + first preview frame", f"{inside_preview:.2f}"],
        [
            f"in an open Blender: import + first Cycles F12, {args.spp} spp",
            f"{inside['import'] + inside['cycles']:.2f}",
        ],
    ]
    print(f"{args.size}^3 float32 grid to a {args.width}x{args.height} image (wall s, min of {args.repeats}):\n")
    print(harness.markdown_table(["step", "wall s"], table))
    if with_vtk:
        ratios = (
            f"VTK / VolViz preview, from the command line: {best['VTK'] / preview_total:.2f}x, "
            f"in an open Blender: {best['VTK'] / inside_preview:.2f}x"
        )
        print(f"\n{ratios}; VTK / VolViz Cycles: {best['VTK'] / cycles_total:.2f}x")


if __name__ == "__main__":
    main()
