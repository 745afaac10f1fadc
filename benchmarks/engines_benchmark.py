"""F12 in the default look (emission-absorption) with each engine, on the demo's scene:
the VolViz engine (the GPU preview), Cycles and EEVEE (the emission style), their time
and their error against the deterministic emission-absorption reference (the Dr.Jit
integrator ``volviz_ea``, 8 x 8 rays per pixel), beside VTK ray-casting the same grid to
an image of the same size (time only: its transfer function and camera are its own).

One Blender session; each engine renders once first ("cold": shader compilation, EEVEE's
tens of seconds on llvmpipe; Cycles' first sync of the scene, its volume octree included
where its volumes are unbiased), then --repeats timed renders ("warm": Cycles with
persistent data, as VolViz sets it, the octree kept). Cycles' rows are unbiased (Final, a
check) and ray-marched at one voxel a step (Draft, Preview).

Usage: .venv/bin/python benchmarks/engines_benchmark.py [--grid 64] [--resolution 256] [--repeats 2]
       [--cycles-spp 16 64 256] [--eevee-samples 16 64] [--smoke]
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

import harness
from first_frame_benchmark import VTK_PEER

SMOKE = {"grid": 16, "resolution": 32, "repeats": 0, "cycles_spp": [1], "eevee_samples": [1]}

SESSION_SCRIPT = """
import json, time
from pathlib import Path
import numpy as np
addon.gpu_shaders.gpu_context.init_gpu()
out, grid, resolution, repeats = Path(argv[0]), int(argv[1]), int(argv[2]), int(argv[3])
cycles_spp, eevee_samples = json.loads(argv[4]), json.loads(argv[5])
scene = addon.addon.bridge.scene_setup.reset_to_empty_scene()
obj, volume, camera = addon.cli.demo.blob_scene(scene, out, grid, resolution)
np.save(out / "grid.npy", volume.data)
effects = addon.core.effects.Effects.for_medium(albedo=0.0, emission=True, environment=True)
question = addon.addon.bridge.scene_snapshot.emission_question(scene)
t = time.perf_counter()
ea = addon.reference.emission_absorption.render_reference(
    question.volume, question.tf, question.camera, pixel_samples=8
)
reference_seconds = time.perf_counter() - t
reference = ea[..., :3] + (1.0 - ea[..., 3:]) * np.asarray(question.environment)

def volviz():
    return addon.addon.bridge.render_setup.render_with_engine(scene)[..., :3]

def cycles(spp, biased=False):
    def render():
        settings = addon.addon.bridge.cycles_render.CyclesSettings(samples=spp, biased_volumes=biased)
        addon.addon.bridge.cycles_render.configure_cycles(scene, effects, settings)
        return addon.addon.bridge.cycles_render.render_cycles(scene)[..., :3]
    return render

def fresh(render):  # the first render of a scene Cycles has not synced: persistent data off
    def first():
        scene.render.use_persistent_data = False
        try:
            return render()
        finally:
            scene.render.use_persistent_data = True
    return first

def eevee(samples):
    def render():
        eevee_render = addon.addon.bridge.eevee_render
        eevee_render.configure_eevee(scene, eevee_render.EeveeSettings(samples=samples))
        return eevee_render.render_eevee(scene)[..., :3]
    return render

rows = []
for name, setting, render in (
    ("VolViz engine", "2 samples/voxel", volviz),
    *(("Cycles", f"{spp} spp", cycles(spp)) for spp in cycles_spp),
    *(("Cycles, ray-marched (Draft, Preview)", f"{spp} spp", cycles(spp, True)) for spp in cycles_spp),
    *(("EEVEE", f"{samples} samples", eevee(samples)) for samples in eevee_samples),
):
    first = fresh(render) if name.startswith("Cycles") else render
    t = time.perf_counter(); image = first(); cold = time.perf_counter() - t
    warm = []
    for _ in range(repeats):
        t = time.perf_counter(); image = render(); warm.append(time.perf_counter() - t)
    m = addon.reference.image_metrics.compare(image, reference)
    addon.addon.bridge.image_files.save_png(out / f"{name}_{setting}.png".replace(" ", "_").replace("/", "_"), image)
    rows.append({"engine": name, "setting": setting, "cold": cold, "seconds": min(warm, default=cold),
                 "rmse": m["rmse"], "max_abs": m["max_abs"], "mean": float(image.mean())})
print(json.dumps({"rows": rows, "reference_seconds": reference_seconds, "reference_mean": float(reference.mean())}))
"""


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grid", type=int, default=64, help="voxels along each side of the demo's blobs")
    parser.add_argument("--resolution", type=int, default=256, help="image width and height")
    parser.add_argument("--repeats", type=int, default=2, help="warm renders (0: the cold one only)")
    parser.add_argument("--cycles-spp", type=int, nargs="+", default=[16, 64, 256], help="a Cycles row each")
    parser.add_argument("--eevee-samples", type=int, nargs="+", default=[16, 64], help="an EEVEE row each")
    parser.add_argument("--images", default=None, help="keep each engine's image (PNG) in this folder")
    args = harness.parse_args(parser, SMOKE, argv)
    with_vtk = harness.peer_installed("vtk")
    with tempfile.TemporaryDirectory(prefix="volviz-engines-") as tmp:
        out = Path(args.images or tmp)
        out.mkdir(parents=True, exist_ok=True)
        measured = harness.run_session(
            SESSION_SCRIPT,
            out,
            args.grid,
            args.resolution,
            args.repeats,
            json.dumps(args.cycles_spp),
            json.dumps(args.eevee_samples),
        )
        vtk = []
        for _ in range(max(args.repeats, 1) if with_vtk else 0):
            t = time.perf_counter()
            subprocess.run(
                [sys.executable, str(VTK_PEER), str(out / "grid.npy"), str(args.resolution), str(args.resolution)]
                + [str(Path(tmp) / "vtk.png")],
                check=True,
                capture_output=True,
            )
            vtk.append(time.perf_counter() - t)
    size = f"{args.resolution}x{args.resolution}"
    print(
        f"The demo's blobs ({args.grid}^3) to a {size} image in the default look, one Blender session "
        f"(min of {args.repeats} warm runs; cold = the first, with shader compilation and Cycles' first "
        "sync). Error against "
        f"volviz_ea (8 x 8 rays per pixel, {measured['reference_seconds']:.1f} s; image mean "
        f"{measured['reference_mean']:.4f}):\n"
    )
    rows = [
        [
            row["engine"],
            row["setting"],
            f"{row['cold']:.2f}",
            f"{row['seconds']:.2f}",
            f"{row['rmse']:.5f}",
            f"{row['max_abs']:.4f}",
            f"{row['mean']:.4f}",
        ]
        for row in measured["rows"]
    ]
    if with_vtk:
        rows.append(
            ["VTK (fixed-point ray cast, own TF; a process with its start)", "composite", "", f"{min(vtk):.2f}"]
        )
        rows[-1] += [""] * 3
    columns = ["engine", "setting", "cold s", "warm s", "RMSE", "max abs", "image mean"]
    print(harness.markdown_table(columns, rows))
    if with_vtk:
        volviz = measured["rows"][0]["seconds"]
        print(f"\nVTK / VolViz engine: {min(vtk) / volviz:.2f}x (VTK's time includes its Python start and file read)")


if __name__ == "__main__":
    main()
