"""Time from a grid file to the first rendered image, as a user gets it from the command
line (each step a fresh process, Blender's start included), beside VTK doing the same
in one script (read the array, ray-cast it offscreen, write a PNG).

VolViz: ``import-grid FILE --blend`` (read, classify, write the VDB, the render-ready
scene), then ``render --engine preview`` (the GPU ray-marcher) and ``render --engine
cycles`` at the same size. VTK: vtkFixedPointVolumeRayCastMapper (its fastest mapper on
this machine, docs/benchmarks.md), composite, same size.

Usage: .venv/bin/python benchmarks/first_frame_benchmark.py [--size 256] [--width 480 --height 270] [--spp 16]
Prints a markdown table (min of --repeats runs).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

VTK_SCRIPT = """
import os, sys, time
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
import numpy as np, vtk
from vtk.util import numpy_support
path, width, height, out = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
volume = np.load(path)
image = vtk.vtkImageData(); image.SetDimensions(*volume.shape); image.SetSpacing(0.01, 0.01, 0.01)
image.GetPointData().SetScalars(numpy_support.numpy_to_vtk(np.ravel(volume, order="F"), deep=True))
lo, hi = np.percentile(volume, (0.5, 99.5))
colors = vtk.vtkColorTransferFunction()
colors.AddRGBPoint(lo, 0, 0, 0); colors.AddRGBPoint(hi, 1, 1, 1)
opacity = vtk.vtkPiecewiseFunction(); opacity.AddPoint(lo, 0.0); opacity.AddPoint(hi, 0.2)
prop = vtk.vtkVolumeProperty(); prop.SetColor(colors); prop.SetScalarOpacity(opacity)
prop.SetInterpolationTypeToLinear()
mapper = vtk.vtkFixedPointVolumeRayCastMapper(); mapper.SetInputData(image)
mapper.SetNumberOfThreads(os.cpu_count() or 2)
actor = vtk.vtkVolume(); actor.SetMapper(mapper); actor.SetProperty(prop)
renderer = vtk.vtkRenderer(); renderer.AddVolume(actor); renderer.ResetCamera()
window = vtk.vtkRenderWindow(); window.SetOffScreenRendering(1); window.AddRenderer(renderer)
window.SetSize(width, height)
window.Render()
grab = vtk.vtkWindowToImageFilter(); grab.SetInput(window); grab.Update()
writer = vtk.vtkPNGWriter(); writer.SetFileName(out); writer.SetInputConnection(grab.GetOutputPort()); writer.Write()
"""


# The same two steps inside one Blender session, as a user of the UI has it open already:
# the import operator's work (read, classify, write the VDB, objects, the render-ready scene)
# and the first frame, preview and Cycles; session start and GPU start not timed.
IN_SESSION_SCRIPT = """
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import blender_session, build_extension
addon = blender_session.open_session(Path(sys.argv[2]), build_extension.build())
import importlib
for name in ("grid_import", "scene_setup", "reference_check"):
    importlib.import_module(addon.__name__ + ".addon." + name)
import bpy
addon.gpu_shaders.gpu_context.init_gpu()
grid, out, width, height, spp = sys.argv[3], sys.argv[4], int(sys.argv[5]), int(sys.argv[6]), int(sys.argv[7])
times = {}
for engine in ("preview", "cycles"):
    scene = addon.addon.scene_setup.reset_to_empty_scene()
    scene.render.resolution_x, scene.render.resolution_y = width, height
    t = time.perf_counter()
    addon.addon.grid_import.import_grid(grid, f"{out}/{engine}.vdb", voxel_size=0.01, collection=scene.collection)
    addon.addon.scene_setup.render_ready(scene)
    times[f"import_{engine}"] = time.perf_counter() - t
    t = time.perf_counter()
    addon.addon.reference_check.render_engine(scene, engine, spp)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--height", type=int, default=270)
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    volviz = [str(ROOT / "volviz")]
    size = ["--resolution", str(args.width), str(args.height)]
    with tempfile.TemporaryDirectory(prefix="volviz-first-frame-") as tmp:
        tmp = Path(tmp)
        np.save(tmp / "grid.npy", _blobs(args.size))
        subprocess.run([*volviz, "info", str(tmp / "grid.npy")], check=True, capture_output=True)  # build once
        rows = {"import-grid --blend": [], "render --engine preview": [], "render --engine cycles": [], "VTK": []}
        session = {"import": [], "preview": [], "cycles": []}
        for _ in range(args.repeats):
            rows["import-grid --blend"].append(
                _timed(
                    [
                        *volviz,
                        "import-grid",
                        str(tmp / "grid.npy"),
                        "--out",
                        str(tmp / "grid.vdb"),
                        "--voxel-size",
                        "0.01",
                        "--blend",
                        str(tmp / "grid.blend"),
                    ]
                )
            )
            rows["render --engine preview"].append(
                _timed(
                    [
                        *volviz,
                        "render",
                        str(tmp / "grid.blend"),
                        "--engine",
                        "preview",
                        *size,
                        "--out",
                        str(tmp / "preview.png"),
                    ]
                )
            )
            rows["render --engine cycles"].append(
                _timed(
                    [
                        *volviz,
                        "render",
                        str(tmp / "grid.blend"),
                        "--engine",
                        "cycles",
                        "--spp",
                        str(args.spp),
                        *size,
                        "--out",
                        str(tmp / "cycles.png"),
                    ]
                )
            )
            done = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    IN_SESSION_SCRIPT,
                    str(ROOT / "scripts"),
                    str(tmp / "home"),
                    str(tmp / "grid.npy"),
                    str(tmp),
                    str(args.width),
                    str(args.height),
                    str(args.spp),
                ],
                check=True,
                capture_output=True,
                text=True,
            )
            measured = json.loads(done.stdout.strip().splitlines()[-1])
            session["import"].append(min(measured["import_preview"], measured["import_cycles"]))
            session["preview"].append(measured["preview"])
            session["cycles"].append(measured["cycles"])
            rows["VTK"].append(
                _timed(
                    [
                        sys.executable,
                        "-c",
                        VTK_SCRIPT,
                        str(tmp / "grid.npy"),
                        str(args.width),
                        str(args.height),
                        str(tmp / "vtk.png"),
                    ]
                )
            )
    best = {name: min(times) for name, times in rows.items()}
    preview_total = best["import-grid --blend"] + best["render --engine preview"]
    cycles_total = best["import-grid --blend"] + best["render --engine cycles"]
    print(f"{args.size}^3 float32 grid to a {args.width}x{args.height} image (wall s, min of {args.repeats}):\n")
    print("| step | wall s |\n|---|---|")
    for name, seconds in best.items():
        print(f"| {name} | {seconds:.2f} |")
    print(f"| VolViz to the first preview image (import + render) | {preview_total:.2f} |")
    print(f"| VolViz to the first Cycles F12 image, {args.spp} spp (import + render) | {cycles_total:.2f} |")
    inside = {name: min(times) for name, times in session.items()}
    print(f"| in an open Blender: import (read, VDB, objects, camera, look) | {inside['import']:.2f} |")
    print(f"| in an open Blender: import + first preview frame | {inside['import'] + inside['preview']:.2f} |")
    print(
        f"| in an open Blender: import + first Cycles F12, {args.spp} spp | {inside['import'] + inside['cycles']:.2f} |"
    )
    inside_preview = inside["import"] + inside["preview"]
    ratios = (
        f"VTK / VolViz preview, from the command line: {best['VTK'] / preview_total:.2f}x, "
        f"in an open Blender: {best['VTK'] / inside_preview:.2f}x"
    )
    print(f"\n{ratios}; VTK / VolViz Cycles: {best['VTK'] / cycles_total:.2f}x")


if __name__ == "__main__":
    main()
