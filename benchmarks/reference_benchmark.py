"""Time for Cycles and for Mitsuba to reach a noise level, on each reference scene.

    .venv/bin/python benchmarks/reference_benchmark.py [--target 0.01] [--scenes NAME ...] [--spp 4 16 64]
        [--reference-spp 256] [--runs 2] [--out DIR] [--smoke]

For each scene of addon/bridge/reference_scenes.py: a reference image (the mean
of both renderers at 256 samples per pixel, which agree within noise), then
each renderer at 4, 16 and 64 samples per pixel: wall time (minimum of 2 runs)
and RMSE against the reference. The samples needed follow RMSE = k / sqrt(spp),
their time the fitted fixed + per-sample cost. Prints a markdown table. Where Mitsuba is
not installed, Cycles alone (its reference too).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import harness
import numpy as np

ROOT = harness.ROOT
SPP = (4, 16, 64)
REFERENCE_SPP = 256
SMOKE = {"scenes": ["environment"], "spp": [1], "reference_spp": 2, "runs": 1}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--target", type=float, default=0.01, help="RMSE to reach (linear radiance)")
    parser.add_argument("--scenes", nargs="+", default=None, help="scenes of reference_scenes.SCENES (all)")
    parser.add_argument("--spp", type=int, nargs="+", default=list(SPP), help="samples per pixel measured")
    parser.add_argument("--reference-spp", type=int, default=REFERENCE_SPP)
    parser.add_argument("--runs", type=int, default=2, help="runs at each spp (the minimum time kept)")
    parser.add_argument("--out", default=str(ROOT / "out" / "benchmarks"))
    args = harness.parse_args(parser, SMOKE, argv)
    out = Path(args.out)
    engines = ("cycles", "mitsuba") if harness.peer_installed("mitsuba") else ("cycles",)
    addon = harness.open_addon()
    import bpy

    scenes, check = addon.addon.bridge.reference_scenes, addon.addon.bridge.render_check
    spps = args.spp
    columns = ["scene", "renderer", f"RMSE at {' / '.join(map(str, spps))} spp", f"s at {spps[-1]} spp"]
    columns += ["to reach the target", "Mitsuba / Cycles time"]
    lines = [
        f"Time to reach RMSE {args.target} (linear radiance, 40x32), {os.cpu_count()} cores; "
        f"reference: {'mean of both renderers' if len(engines) == 2 else 'Cycles'} at {args.reference_spp} spp.",
        "",
        harness.table_header(columns),
    ]
    # Mitsuba's media do not emit: the emission-style scenes are checked against volviz_ea.
    scattering = [name for name, spec in scenes.SCENES.items() if spec.style == "scattering"]
    for name in args.scenes or scattering:
        spec = scenes.SCENES[name]
        if spec.style != "scattering":
            raise SystemExit(f"{name}: an emission-style scene (checked against volviz_ea, not Mitsuba)")
        path = scenes.build_scene(spec, out / "reference_scenes" / name)
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
        question = addon.addon.bridge.scene_snapshot.reference_scene_of(scene)
        reference = np.mean([check.render_engine(scene, e, args.reference_spp, 99, question) for e in engines], axis=0)
        reach = {}
        for engine in engines:
            rmse, seconds = [], []
            for spp in spps:
                walls = []
                for run in range(args.runs):
                    t = time.perf_counter()
                    image = check.render_engine(scene, engine, spp, seed=run, reference=question)
                    walls.append(time.perf_counter() - t)
                seconds.append(min(walls))
                rmse.append(float(np.sqrt(np.mean((image - reference) ** 2))))
            # Model: time = fixed + per_sample * spp (scene sync is the fixed part), and
            # RMSE = k / sqrt(spp) (Monte Carlo); the spp that reaches the target, then its time.
            per_sample = max(0.0, (seconds[-1] - seconds[0]) / max(spps[-1] - spps[0], 1))
            fixed = max(0.0, seconds[0] - per_sample * spps[0])
            k = float(np.median([r * np.sqrt(n) for r, n in zip(rmse, spps, strict=True)]))
            needed = (k / args.target) ** 2
            reach[engine] = fixed + per_sample * needed
            ratio = f"{reach['mitsuba'] / reach['cycles']:.2f}" if engine == "mitsuba" else ""
            lines.append(
                harness.table_row(
                    [name, engine, " / ".join(f"{r:.4f}" for r in rmse), f"{seconds[-1]:.2f}"]
                    + [f"{needed:.0f} spp, {reach[engine]:.1f} s", ratio]
                )
            )
    table = "\n".join(lines)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / "reference_benchmark.md").write_text(table + "\n")
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
