"""The lit preview against Cycles (``volviz check --engine preview``): the scene's
scattering volumes drawn by the lit preview (single scattering of the scene's suns and point
lights with shadows, the world as ambient light) and rendered by Cycles with no volume
bounces (single scattering, the same question), reported as the RMSE over the Cycles
image's range and an image of the difference, beside Cycles' own noise (half the RMSE of
two independent runs' difference, over the mean of ``runs``) so a difference below the noise
is told apart from one above it.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ...core.effects import Effects
from ...core.errors import VolVizError
from ...reference.image_metrics import rmse
from .cycles_render import CyclesSettings, configure_cycles, render_cycles, unbiased_volumes
from .image_files import save_exr, save_png
from .render_setup import render_with_engine
from .scene_snapshot import volviz_objects

# What the lit check holds the lit preview to: within 2 % of the image's range of converged
# Cycles (RMSE over that range).
LIT_VS_CYCLES_RANGE = 0.02


def lit_check_steps(scene, spp: int, runs: int, out_dir):
    """The check as a generator of (renders done, renders in all); returns the report. The
    volumes' Lighting is set to Lit for the preview render and put back after it."""
    if runs < 2:
        raise VolVizError("the noise estimate needs at least 2 Cycles runs", element="runs")
    objects = volviz_objects(scene)
    if not objects:
        raise VolVizError("the check needs a VolViz volume; the scene has none", element="scene")
    for obj in objects:
        if obj.volviz.style != "scattering" or obj.volviz.is_labels:
            raise VolVizError("the lit preview predicts the scattering style of a scalar volume", element=obj.name)
    if scene.camera is None:
        raise VolVizError("the scene has no camera", element="scene")
    out = Path(out_dir)
    total = runs + 1
    saved = [(obj, obj.volviz.lighting, obj.volviz.preview_mode) for obj in objects]
    t = time.perf_counter()
    try:
        for obj in objects:
            obj.volviz.lighting, obj.volviz.preview_mode = "lit", "composite"
        preview = render_with_engine(scene)[..., :3]
    finally:
        for obj, lighting, mode in saved:
            obj.volviz.lighting, obj.volviz.preview_mode = lighting, mode
    timings = {"preview": time.perf_counter() - t, "cycles": 0.0}
    yield 1, total
    effects = Effects(emission=False, scattering="single", environment=True)
    runs_images = []
    with unbiased_volumes(scene):
        for k in range(runs):
            t = time.perf_counter()
            configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=k))
            runs_images.append(render_cycles(scene)[..., :3])
            timings["cycles"] += time.perf_counter() - t
            yield k + 2, total
    cycles = np.mean(runs_images, axis=0)
    image_range = float(cycles.max() - cycles.min()) or 1.0
    difference = rmse(preview, cycles)
    # One run's noise is the RMSE of two runs' difference over sqrt 2; the mean's, over sqrt(runs).
    noise = rmse(runs_images[0], runs_images[1]) / np.sqrt(2.0) / np.sqrt(runs)
    relative = difference / image_range
    passed = relative <= LIT_VS_CYCLES_RANGE
    out.mkdir(parents=True, exist_ok=True)
    save_exr(out / "preview.exr", preview)
    save_png(out / "preview.png", preview)
    save_exr(out / "cycles.exr", cycles)
    save_png(out / "cycles.png", cycles)
    save_exr(out / "difference.exr", preview - cycles)
    save_png(out / "difference.png", np.abs(preview - cycles) * 10.0)
    converged = noise < 0.5 * difference
    report = {
        "command": "check",
        "engine": "preview",
        "method": "the lit preview against Cycles (single scattering, no volume bounces)",
        "passed": bool(passed),
        "metrics": {
            "rmse": difference,
            "image_range": image_range,
            "rmse_over_range": relative,
            "bound": LIT_VS_CYCLES_RANGE,
            "cycles_noise_rmse": noise,
            "cycles_noise_below_difference": bool(converged),
        },
        "spp": spp,
        "runs": runs,
        "timings": timings,
        "outputs": {name: str(out / name) for name in ("preview.exr", "cycles.exr", "difference.exr", "report.md")},
    }
    verdict = "PASS" if passed else "FAIL"
    (out / "report.md").write_text(
        "\n".join(
            [
                "# VolViz check: the lit preview against Cycles",
                "",
                f"**{verdict}**: RMSE {difference:.4g} = {100 * relative:.2f} % of the image's range "
                f"({image_range:.4g}); bound {100 * LIT_VS_CYCLES_RANGE:.0f} %.",
                "",
                f"Cycles' own noise (the mean of {runs} runs at {spp} samples per pixel): RMSE {noise:.4g}, "
                + ("below half the difference: what is left is the preview's." if converged else
                   "not below half the difference: raise --spp to tell the preview's error from the noise."),
                "",
                f"Time: the lit preview {timings['preview']:.2f} s (shadow volume included), Cycles "
                f"{timings['cycles']:.1f} s.",
                "",
                "![preview](preview.png) ![Cycles](cycles.png) ![difference x10](difference.png)",
                "",
            ]
        )
    )  # fmt: skip
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float))
    return report
