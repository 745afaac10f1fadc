"""The preview's lighting on this machine (issue 23): the shaded composite (gradients on
the fly and from a texture) and the lit preview (its shadow volume cached, and recomputed
at three resolutions) beside the unlit composite and VTK's shaded composite
(``vtkVolumeProperty.ShadeOn``, both mappers) on the same volume, view, TF and sample
distance; error of each against VolViz's own at 16 samples per voxel.

    .venv/bin/python benchmarks/lighting_benchmark.py [--size 256] [--resolution 512] [--repeats 3] [--out DIR]
        [--smoke]

Prints a markdown table and writes it with a JSON copy to --out. Speed is the minimum wall
time of the repeats after one untimed frame. VTK's shading (its light kit's headlight, its
own gradient estimate) is not VolViz's, so its error against VolViz's reference carries that
difference too: the ratio of frame rates is the figure that counts.
"""

from __future__ import annotations

import json
import math
import os
import time

import harness
import numpy as np
from preview_benchmark import benchmark_scene, errors, run_vtk_peer


def main() -> None:
    bench = benchmark_scene(__doc__.splitlines()[0])
    args, out, addon, gpu_info = bench.args, bench.out, bench.addon, bench.gpu_info
    volume, tf, fov, cam = bench.volume, bench.tf, bench.fov, bench.cam
    from volviz.core.lighting import Light, Lights, Shading, shadow_shape
    from volviz.core.preview_settings import PreviewSettings

    raymarch = addon.gpu_shaders.raymarch
    resources = raymarch.VolumeResources.create(volume, tf)
    sun = (Light("sun", (0.45, -0.65, -0.6), 3.0),)

    def lit(resolution):
        return Lights(sun, world=(0.1, 0.1, 0.12), anisotropy=0.3, shadow_resolution=resolution)

    def render(settings):
        return raymarch.render_offscreen(resources, cam, settings)

    references = {
        "composite": render(PreviewSettings(samples_per_voxel=16, early_termination=0.0)),
        "shaded": render(
            PreviewSettings(samples_per_voxel=16, early_termination=0.0, shaded=Shading(gradient="central"))
        ),
        "lit": render(PreviewSettings(samples_per_voxel=16, early_termination=0.0, lit=lit(128))),
    }
    cases = [
        ("composite", "unlit, 2 spv", PreviewSettings(), 0),
        ("shaded", "central differences, 2 spv", PreviewSettings(shaded=Shading(gradient="central")), 0),
        (
            "shaded",
            "gradient texture (RGBA16F), 2 spv",
            PreviewSettings(shaded=Shading(gradient="texture")),
            8 * volume.data.size,
        ),
        *[
            (
                "lit",
                f"sun + world, shadow {n}, cached, 2 spv",
                PreviewSettings(lit=lit(n)),
                16 * 3 * int(np.prod(shadow_shape(volume.shape, n))),
            )
            for n in (32, 64, 128)
        ],
    ]
    rows = []
    for kind, label, settings, extra_bytes in cases:
        wall, cpu, image = harness.timed(lambda s=settings: render(s), args.repeats)
        rmse, worst = errors(image[..., :3], references[kind][..., :3])
        row = {
            "renderer": "VolViz (gpu module)",
            "lighting": kind,
            "setting": label,
            "fps": 1.0 / wall,
            "seconds": wall,
            "rmse": rmse,
            "max_error": worst,
            "extra_mb": extra_bytes / 2**20,
        }
        if kind == "lit":
            recompute = []
            for _ in range(args.repeats):
                resources.clear_shadow()
                t = time.perf_counter()
                render(settings)
                recompute.append(time.perf_counter() - t - wall)
            row["shadow_recompute_s"] = max(min(recompute), 0.0)
        rows.append(row)

    runs = [["fixed_point", "composite_shaded"], ["gpu", "composite_shaded"]]
    vtk_results = run_vtk_peer(volume, tf, cam, fov, args.repeats, out, "vtk_lighting", runs)
    names = {"fixed_point": "VTK vtkFixedPointVolumeRayCastMapper (CPU)", "gpu": "VTK vtkGPUVolumeRayCastMapper"}
    for key, result in vtk_results.items():
        mapper = key.split(":")[0]
        if "error" in result:
            rows.append({"renderer": names[mapper], "lighting": "shaded", "setting": result["error"], "fps": math.nan})
            continue
        rmse, worst = errors(np.load(result["image"]), references["shaded"][..., :3])
        rows.append(
            {
                "renderer": names[mapper],
                "lighting": "shaded",
                "setting": "ShadeOn, sample distance voxel/2",
                "fps": 1.0 / result["seconds"],
                "seconds": result["seconds"],
                "rmse": rmse,
                "max_error": worst,
                "extra_mb": 0.0,
            }
        )
    vtk_fps = [r["fps"] for r in rows if r["renderer"].startswith("VTK") and np.isfinite(r["fps"])]
    best_vtk = max(vtk_fps, default=math.nan)
    columns = ["renderer", "lighting", "setting", "fps", "RMSE", "max error", "extra MB", "shadow recompute s"]
    columns.append("fps / best VTK shaded")
    cells = [
        [r["renderer"], r["lighting"], r["setting"], f"{r['fps']:.2f}", f"{r.get('rmse', math.nan):.1e}"]
        + [f"{r.get('max_error', math.nan):.1e}", f"{r.get('extra_mb', math.nan):.0f}"]
        + [f"{r.get('shadow_recompute_s', math.nan):.2f}", f"{r['fps'] / best_vtk:.2f}"]
        for r in rows
    ]
    text = (
        f"Lighting benchmark: {args.size}^3 float volume, {args.resolution}x{args.resolution}, "
        f"{gpu_info.renderer}, {os.cpu_count()} cores; error against VolViz at 16 samples per voxel "
        "(the lit rows: shadow volume 128).\n\n" + harness.markdown_table(columns, cells)
    )
    print(text)
    (out / "lighting_benchmark.md").write_text(text + "\n")
    (out / "lighting_benchmark.json").write_text(json.dumps(rows, indent=2, default=float))


if __name__ == "__main__":
    main()
