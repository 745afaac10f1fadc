"""From a Python session to the first image of a grid file: VolViz as a library
(``volviz.read`` + ``volviz.preview``; ``volviz.Scene`` + ``render("cycles")``, later calls
the same scene from another side, and a new scene of the file) beside VTK's
one script, PyVista's ``add_volume`` + ``screenshot`` and yt's volume rendering, on the same
file and image size, each in a fresh Python process: its import, its first call (VolViz's
includes Blender's start and the GPU's) and its later calls in the same process. Then the
command line's wait where no Blender is needed: ``--help``, ``info`` of a .npy, beside
``info`` of a .vdb (which starts Blender).

Usage: .venv/bin/python benchmarks/library_benchmark.py [--size 256] [--width 512 --height 512] [--spp 16]
       [--calls 3] [--repeats 2] [--smoke]
Prints markdown tables (each number the min over --repeats processes; "later" the min of a
process's calls after its first).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness
import numpy as np
from first_frame_benchmark import _blobs

ROOT = harness.ROOT
PEERS = harness.HERE / "library_peers.py"
SMOKE = {"size": 16, "width": 32, "height": 18, "spp": 1, "calls": 2, "repeats": 1}

LIBRARY_SCRIPT = """
import json, sys, time
t = time.perf_counter()
import volviz
imported = time.perf_counter() - t
path, width, height, spp, calls = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
preview, cycles = [], []
for _ in range(calls):
    t = time.perf_counter()
    image = volviz.preview(volviz.read(path, voxel_size=0.01), width=width, height=height)
    preview.append(time.perf_counter() - t)
t = time.perf_counter()
scene = volviz.Scene(volviz.read(path, voxel_size=0.01), resolution=(width, height))
frame = scene.render("cycles", spp=spp)
cycles.append(time.perf_counter() - t)
for k in range(1, calls):  # the same scene from another side: Cycles keeps its data
    t = time.perf_counter()
    scene.frame(direction=(1.0, -1.3 + 0.4 * k, 0.8))
    frame = scene.render("cycles", spp=spp)
    cycles.append(time.perf_counter() - t)
t = time.perf_counter()
scene = volviz.Scene(volviz.read(path, voxel_size=0.01), resolution=(width, height))
scene.render("cycles", spp=spp)
new_scene = time.perf_counter() - t
print(json.dumps({"import": imported, "preview": preview, "cycles": cycles, "new_scene": new_scene,
                  "alpha": float(image.alpha.mean()), "cycles_mean": float(frame.rgb.mean())}))
"""


def _process(command: list, env=None) -> tuple[dict, float]:
    """(the JSON a process printed last, its wall seconds start to end)."""
    t = time.perf_counter()
    done = subprocess.run(command, check=True, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    return json.loads(done.stdout.strip().splitlines()[-1]), wall


def _wall(command: list, env=None) -> float:
    t = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env=env)
    return time.perf_counter() - t


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--width", type=int, default=512)
    parser.add_argument("--height", type=int, default=512)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--calls", type=int, default=3)
    parser.add_argument("--repeats", type=int, default=2)
    args = harness.parse_args(parser, SMOKE, argv)
    peers = [p for p in ("vtk", "pyvista", "yt") if harness.peer_installed(p)]
    size = [str(args.width), str(args.height)]
    env = dict(os.environ, VOLVIZ_BLENDER_HOME=str(harness.blender_home()))
    rows = {"volviz preview": [], "volviz cycles": [], "volviz cycles, a new scene": [], **{p: [] for p in peers}}
    with tempfile.TemporaryDirectory(prefix="volviz-library-") as tmp:
        grid = str(Path(tmp) / "grid.npy")
        np.save(grid, _blobs(args.size))
        for _ in range(args.repeats):
            lib, wall = _process(
                [sys.executable, "-c", LIBRARY_SCRIPT, grid, *size, str(args.spp), str(args.calls)], env
            )
            rows["volviz preview"].append((lib["import"], lib["preview"][0], min(lib["preview"][1:]), None))
            rows["volviz cycles"].append((lib["import"], lib["cycles"][0], min(lib["cycles"][1:]), wall))
            rows["volviz cycles, a new scene"].append((lib["import"], lib["cycles"][0], lib["new_scene"], wall))
            for peer in peers:
                out, wall = _process([sys.executable, str(PEERS), peer, grid, *size, str(args.calls)])
                rows[peer].append((out["import"], out["calls"][0], min(out["calls"][1:]), wall))
        cli = [str(ROOT / "volviz")]
        vdb = str(Path(tmp) / "grid.vdb")
        subprocess.run(
            [*cli, "import-grid", grid, "--out", vdb, "--voxel-size", "0.01"], check=True, env=env, capture_output=True
        )
        waits = {
            "./volviz --help": min(_wall([*cli, "--help"], env) for _ in range(3)),
            "./volviz --version": min(_wall([*cli, "--version"], env) for _ in range(3)),
            "./volviz info grid.npy (no Blender)": min(_wall([*cli, "info", grid], env) for _ in range(3)),
            "./volviz info grid.vdb (Blender's openvdb)": min(_wall([*cli, "info", vdb], env) for _ in range(3)),
        }
    best = {
        name: tuple(min(r[k] for r in runs) if runs[0][k] is not None else None for k in range(4))
        for name, runs in rows.items()
    }
    table = []
    for name, (imported, first, later, _wall_s) in best.items():
        table.append([name, f"{imported:.2f}", f"{first:.2f}", f"{imported + first:.2f}", f"{later:.2f}"])
    print(
        f"{args.size}^3 float32 grid file (.npy) to a {args.width}x{args.height} image, Cycles at {args.spp} spp "
        f"(s, min of {args.repeats} processes, {args.calls} calls each):\n"
    )
    print(
        harness.markdown_table(["in a Python session", "import", "first call", "import + first", "later call"], table)
    )
    first_preview = best["volviz preview"][0] + best["volviz preview"][1]
    later = best["volviz preview"][2]
    lines = []
    for peer in peers:
        first = best[peer][0] + best[peer][1]
        lines.append(
            f"{peer}: later call {best[peer][2] / later:.2f}x VolViz's preview, "
            f"first (import + call) {first_preview / first:.2f}x of {peer}'s"
        )
    print("\n" + "\n".join(lines))
    print("\nThe command line's wait (wall s, min of 3):\n")
    print(harness.markdown_table(["command", "wall s"], [[k, f"{v:.2f}"] for k, v in waits.items()]))


if __name__ == "__main__":
    main()
