"""F12 in the default look (emission-absorption) with each engine, on the demo's scene:
the VolViz engine (the GPU preview), Cycles and EEVEE (the emission style), their time
and their error against the deterministic emission-absorption reference (the Dr.Jit
integrator ``volviz_ea``, 8 x 8 rays per pixel), beside VTK ray-casting the same grid to
an image of the same size (time only: its transfer function and camera are its own).

One Blender session; each engine renders once untimed first (shader compilation: EEVEE's
takes tens of seconds on llvmpipe, reported as "cold"), then --repeats timed renders.

Usage: .venv/bin/python benchmarks/engines_benchmark.py [--grid 64] [--resolution 256] [--repeats 2]
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from first_frame_benchmark import VTK_SCRIPT  # noqa: E402 (the peer's script, one copy)

SESSION_SCRIPT = """
import json, sys, time
from pathlib import Path
sys.path.insert(0, sys.argv[1])
import blender_session, build_extension
addon = blender_session.open_session(Path(sys.argv[2]), build_extension.build())
import importlib
for name in ("addon.preview_engine", "addon.cycles_render", "addon.eevee_render", "addon.scene_snapshot",
             "cli.demo", "reference.emission_absorption", "reference.image_metrics"):
    importlib.import_module(addon.__name__ + "." + name)
import numpy as np
addon.gpu_shaders.gpu_context.init_gpu()
out, grid, resolution, repeats = Path(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), int(sys.argv[6])
scene = addon.addon.scene_setup.reset_to_empty_scene()
obj, volume, camera = addon.cli.demo.blob_scene(scene, out, grid, resolution)
np.save(out / "grid.npy", volume.data)
effects = addon.core.effects.Effects.for_medium(albedo=0.0, emission=True, environment=True)
question = addon.addon.scene_snapshot.emission_question(scene)
t = time.perf_counter()
ea = addon.reference.emission_absorption.render_reference(
    question.volume, question.tf, question.camera, pixel_samples=8
)
reference_seconds = time.perf_counter() - t
reference = ea[..., :3] + (1.0 - ea[..., 3:]) * np.asarray(question.environment)

def volviz():
    return addon.addon.preview_engine.render_with_engine(scene)[..., :3]

def cycles(spp):
    def render():
        settings = addon.addon.cycles_render.CyclesSettings(samples=spp)
        addon.addon.cycles_render.configure_cycles(scene, effects, settings)
        return addon.addon.cycles_render.render_cycles(scene)[..., :3]
    return render

def eevee(samples):
    def render():
        addon.addon.eevee_render.configure_eevee(scene, addon.addon.eevee_render.EeveeSettings(samples=samples))
        return addon.addon.eevee_render.render_eevee(scene)[..., :3]
    return render

rows = []
for name, setting, render in (
    ("VolViz engine", "2 samples/voxel", volviz),
    ("Cycles", "16 spp", cycles(16)), ("Cycles", "64 spp", cycles(64)), ("Cycles", "256 spp", cycles(256)),
    ("EEVEE", "16 samples", eevee(16)), ("EEVEE", "64 samples", eevee(64)),
):
    t = time.perf_counter(); image = render(); cold = time.perf_counter() - t
    warm = []
    for _ in range(repeats):
        t = time.perf_counter(); image = render(); warm.append(time.perf_counter() - t)
    m = addon.reference.image_metrics.compare(image, reference)
    addon.addon.image_files.save_png(out / f"{name}_{setting}.png".replace(" ", "_").replace("/", "_"), image)
    rows.append({"engine": name, "setting": setting, "cold": cold, "seconds": min(warm), "rmse": m["rmse"],
                 "max_abs": m["max_abs"], "mean": float(image.mean())})
print(json.dumps({"rows": rows, "reference_seconds": reference_seconds, "reference_mean": float(reference.mean())}))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=64, help="voxels along each side of the demo's blobs")
    parser.add_argument("--resolution", type=int, default=256, help="image width and height")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--images", default=None, help="keep each engine's image (PNG) in this folder")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="volviz-engines-") as tmp:
        out = Path(args.images or tmp)
        out.mkdir(parents=True, exist_ok=True)
        done = subprocess.run(
            [
                sys.executable,
                "-c",
                SESSION_SCRIPT,
                str(ROOT / "scripts"),
                str(Path(tmp) / "home"),
                str(out),
                str(args.grid),
                str(args.resolution),
                str(args.repeats),
            ],
            check=True,
            capture_output=True,
            text=True,
        )
        measured = json.loads(done.stdout.strip().splitlines()[-1])
        vtk = []
        for _ in range(args.repeats):
            t = time.perf_counter()
            subprocess.run(
                [sys.executable, "-c", VTK_SCRIPT, str(out / "grid.npy"), str(args.resolution), str(args.resolution)]
                + [str(Path(tmp) / "vtk.png")],
                check=True,
                capture_output=True,
            )
            vtk.append(time.perf_counter() - t)
    size = f"{args.resolution}x{args.resolution}"
    print(
        f"The demo's blobs ({args.grid}^3) to a {size} image in the default look, one Blender session "
        f"(min of {args.repeats} warm runs; cold = the first, with shader compilation). Error against "
        f"volviz_ea (8 x 8 rays per pixel, {measured['reference_seconds']:.1f} s; image mean "
        f"{measured['reference_mean']:.4f}):\n"
    )
    print("| engine | setting | cold s | warm s | RMSE | max abs | image mean |\n|---|---|---|---|---|---|---|")
    for row in measured["rows"]:
        print(
            f"| {row['engine']} | {row['setting']} | {row['cold']:.2f} | {row['seconds']:.2f} | "
            f"{row['rmse']:.5f} | {row['max_abs']:.4f} | {row['mean']:.4f} |"
        )
    print(f"| VTK (fixed-point ray cast, own TF; a process with its start) | composite | | {min(vtk):.2f} | | | |")
    volviz = measured["rows"][0]["seconds"]
    print(f"\nVTK / VolViz engine: {min(vtk) / volviz:.2f}x (VTK's time includes its Python start and file read)")


if __name__ == "__main__":
    main()
