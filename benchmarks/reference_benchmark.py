"""Time for Cycles and for Mitsuba to reach a noise level, on each reference scene.

    .venv/bin/python benchmarks/reference_benchmark.py [--target 0.01] [--out DIR]

For each scene of addon/reference_scenes.py: a reference image (the mean
of both renderers at 256 samples per pixel, which agree within noise), then
each renderer at 4, 16 and 64 samples per pixel: wall time (minimum of 2 runs)
and RMSE against the reference. The samples needed follow RMSE = k / sqrt(spp),
their time the fitted fixed + per-sample cost. Prints a markdown table.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "benchmarks")]

from preview_benchmark import open_addon  # noqa: E402

SPP = (4, 16, 64)
REFERENCE_SPP = 256


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, default=0.01, help="RMSE to reach (linear radiance)")
    parser.add_argument("--out", default=str(ROOT / "out" / "benchmarks"))
    args = parser.parse_args()
    out = Path(args.out)
    addon = open_addon()
    import bpy

    scenes, check = addon.addon.reference_scenes, addon.addon.reference_check
    lines = [
        f"Time to reach RMSE {args.target} (linear radiance, 40x32), {os.cpu_count()} cores; "
        f"reference: mean of both renderers at {REFERENCE_SPP} spp.",
        "",
        "| scene | renderer | RMSE at 4 / 16 / 64 spp | s at 64 spp | to reach the target | Mitsuba / Cycles time |",
        "|---|---|---|---|---|---|",
    ]
    for name, spec in scenes.SCENES.items():
        path = scenes.build_scene(spec, out / "reference_scenes" / name)
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
        question = addon.addon.scene_snapshot.reference_scene_of(scene)
        reference = np.mean(
            [check.render_engine(scene, e, REFERENCE_SPP, 99, question) for e in ("cycles", "mitsuba")], axis=0
        )
        reach = {}
        for engine in ("cycles", "mitsuba"):
            rmse, seconds = [], []
            for spp in SPP:
                walls = []
                for run in range(2):
                    t = time.perf_counter()
                    image = check.render_engine(scene, engine, spp, seed=run, reference=question)
                    walls.append(time.perf_counter() - t)
                seconds.append(min(walls))
                rmse.append(float(np.sqrt(np.mean((image - reference) ** 2))))
            # Model: time = fixed + per_sample * spp (scene sync is the fixed part), and
            # RMSE = k / sqrt(spp) (Monte Carlo); the spp that reaches the target, then its time.
            per_sample = max(0.0, (seconds[-1] - seconds[0]) / (SPP[-1] - SPP[0]))
            fixed = max(0.0, seconds[0] - per_sample * SPP[0])
            k = float(np.median([r * np.sqrt(n) for r, n in zip(rmse, SPP, strict=True)]))
            needed = (k / args.target) ** 2
            reach[engine] = fixed + per_sample * needed
            ratio = f"{reach['mitsuba'] / reach['cycles']:.2f}" if engine == "mitsuba" else ""
            lines.append(
                f"| {name} | {engine} | {' / '.join(f'{r:.4f}' for r in rmse)} | {seconds[-1]:.2f} | "
                f"{needed:.0f} spp, {reach[engine]:.1f} s | {ratio} |"
            )
    table = "\n".join(lines)
    print(table)
    (out / "reference_benchmark.md").write_text(table + "\n")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
