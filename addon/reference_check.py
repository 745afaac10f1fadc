"""Final renders of a Blender scene (Cycles, Mitsuba, or the preview) and the
check that Cycles and Mitsuba agree within their Monte Carlo noise."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..core.errors import VolVizError
from ..core.progress import run_with_progress
from ..core.terminal import captured_output
from ..core.transfer_function import TransferFunction
from ..reference.image_metrics import compare
from ..reference.mitsuba_render import render_mitsuba
from ..reference.mitsuba_scene import ReferenceScene
from ..reference.noise_test import compare_within_noise
from .cycles_render import CyclesSettings, configure_cycles, render_cycles
from .eevee_render import EeveeSettings, configure_eevee, render_eevee
from .image_files import save_exr, save_image, save_png
from .preview_engine import render_with_engine
from .scene_snapshot import emission_question, reference_scene_of, render_effects, volviz_objects

ENGINES = ("cycles", "eevee", "mitsuba", "preview")


def render_engine(scene, engine: str, spp: int, seed: int = 0, reference: ReferenceScene | None = None) -> np.ndarray:
    """(height, width, 3) linear RGB of the scene camera's view with one engine."""
    if engine not in ENGINES:
        raise VolVizError(f"unknown engine {engine!r} (known: {', '.join(ENGINES)})", element="engine")
    if engine == "preview":
        return render_with_engine(scene)[..., :3]  # F12 with the VolViz engine
    if engine == "eevee":
        configure_eevee(scene, EeveeSettings(samples=spp))
        return render_eevee(scene)[..., :3]
    if engine == "mitsuba":
        return render_mitsuba(reference or reference_scene_of(scene), spp=spp, seed=seed)
    effects = reference.effects if reference is not None else render_effects(scene)
    configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=seed))
    return render_cycles(scene)[..., :3]


def scaled_extinction(tf: TransferFunction, factor: float) -> TransferFunction:
    """The same TF with every extinction multiplied (to see the check fail)."""
    return replace(tf, extinction_points=tuple((u, s * factor) for u, s in tf.extinction_points))


def write_check_images(out: Path, images: dict, result) -> None:
    """Each renderer's mean (EXR and PNG), the first minus the second (EXR, and x10 as PNG)
    and the |t| image over its threshold."""
    for name, image in images.items():
        save_exr(out / f"{name}.exr", image)
        save_png(out / f"{name}.png", image)
    first, second = images.values()
    save_exr(out / "difference.exr", first - second)
    save_png(out / "difference.png", np.abs(first - second) * 10.0)
    save_png(out / "t_score.png", np.abs(result.t) / max(result.threshold, 1e-30))


def check_steps(scene, spp: int, runs: int, out_dir, mitsuba_reference: ReferenceScene | None = None):
    """The check as a generator: yields (renders done, renders in all) after each render,
    then returns the report (``StopIteration.value``). Nothing is written until every
    render is done, so stopping early (a cancelled operator) leaves no partial output.

    mitsuba_reference : ask Mitsuba a different question (tests perturb it to see the check fail).
    """
    if runs < 3:
        raise VolVizError("the noise estimate needs at least 3 runs per renderer", element="runs")
    out = Path(out_dir)
    objects = volviz_objects(scene)
    if len(objects) == 1 and objects[0].volviz.style == "emission":
        return (yield from emission_check_steps(scene, spp, runs, out, mitsuba_reference))
    reference = reference_scene_of(scene)
    skipped = reference.effects.skipped()
    total = 2 * runs + len(skipped)
    images = {"cycles": [], "mitsuba": []}
    timings = {"cycles": 0.0, "mitsuba": 0.0}
    for k in range(runs):
        for n, engine in enumerate(("cycles", "mitsuba")):
            t = time.perf_counter()
            question = mitsuba_reference if engine == "mitsuba" and mitsuba_reference else reference
            images[engine].append(render_engine(scene, engine, spp, seed=k, reference=question))
            timings[engine] += time.perf_counter() - t
            yield 2 * k + n + 1, total
    # What the effects left out would have cost: one Mitsuba render each that simulates them,
    # its time against a simulated run's, and how much the image moves (beside the noise).
    costs = []
    noise = compare(images["mitsuba"][0], images["mitsuba"][1])["rmse"]
    for j, (effect, depth) in enumerate(skipped):
        t = time.perf_counter()
        with_effect = render_mitsuba(reference, spp=spp, seed=0, max_depth=depth)
        costs.append(
            {
                "effect": effect,
                "mitsuba_seconds": time.perf_counter() - t,
                "simulated_mitsuba_seconds": timings["mitsuba"] / runs,
                "image_change_rmse": compare(with_effect, images["mitsuba"][0])["rmse"],
                "run_to_run_rmse": noise,
            }
        )
        yield 2 * runs + j + 1, total
    out.mkdir(parents=True, exist_ok=True)
    result = compare_within_noise(np.array(images["cycles"]), np.array(images["mitsuba"]))
    means = {engine: np.mean(images[engine], axis=0) for engine in images}
    write_check_images(out, means, result)
    report = {
        "command": "check",
        "passed": result.passed,
        "noise_test": result.as_dict(),
        "effects": reference.effects.describe(),
        "simulated": {
            "cycles_volume_bounces": reference.effects.cycles_volume_bounces,
            "mitsuba_max_depth": reference.effects.mitsuba_max_depth,
        },
        "skipped": costs,
        "metrics": compare(means["cycles"], means["mitsuba"]),
        "spp": spp,
        "runs": runs,
        "timings": timings,
        "outputs": {
            name: str(out / name)
            for name in ("cycles.exr", "mitsuba.exr", "difference.exr", "t_score.png", "report.md")
        },
    }
    verdict = "PASS: Cycles and Mitsuba agree within noise" if result.passed else "FAIL: they differ beyond noise"
    (out / "report.md").write_text(
        "\n".join(
            [
                "# VolViz reference check",
                "",
                f"**{verdict}** (false-alarm rate {result.as_dict()['false_alarm_rate']} for the whole check).",
                "",
                f"- image means: Welch t = {result.global_t:.2f}, bound {result.global_threshold:.2f}",
                f"- {result.tests} block-channel tests (4x4 pixels), Sidak-corrected: |t| bound "
                f"{result.threshold:.2f}, worst {result.worst_t:.2f}, failing {100 * result.failing_fraction:.2f} %; "
                f"{result.unresolved} blocks unresolved (only one renderer's samples varied)",
                "",
                f"{runs} runs per renderer at {spp} samples per pixel; effects {reference.effects.describe()}; "
                f"Cycles volume bounces {reference.effects.cycles_volume_bounces}, Mitsuba max_depth "
                f"{reference.effects.mitsuba_max_depth}.",
                "",
                f"Time: Cycles {timings['cycles']:.1f} s, Mitsuba {timings['mitsuba']:.1f} s.",
                "",
                *_skipped_lines(costs),
                "![Cycles](cycles.png) ![Mitsuba](mitsuba.png) ![difference x10](difference.png) "
                "![|t| / threshold](t_score.png)",
                "",
            ]
        )
    )
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float))
    return report


EA_PIXEL_SAMPLES = 8  # sub-pixel rays per axis: the reference integrates each pixel's box as the film does


def emission_check_steps(scene, spp: int, runs: int, out: Path, question: ReferenceScene | None = None):
    """The check for an emission-style volume: ``runs`` Cycles renders against the Dr.Jit
    emission-absorption integrator ``volviz_ea`` (deterministic: ray marching at 1/32 voxel,
    8 x 8 rays per pixel), by one-sample t tests (``compare_to_deterministic``). Same outputs
    as the scattering check, ``volviz_ea.*`` in place of ``mitsuba.*``."""
    from ..core.effects import Effects
    from ..reference.emission_absorption import render_reference
    from ..reference.noise_test import compare_to_deterministic

    reference = emission_question(scene)
    question = question or reference
    effects = Effects.for_medium(albedo=0.0, emission=True, environment=max(reference.environment) > 0)
    total = runs + 1
    runs_images, timings = [], {"cycles": 0.0, "volviz_ea": 0.0}
    for k in range(runs):
        t = time.perf_counter()
        configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=k))
        runs_images.append(render_cycles(scene)[..., :3])
        timings["cycles"] += time.perf_counter() - t
        yield k + 1, total
    t = time.perf_counter()
    ea = render_reference(question.volume, question.tf, question.camera, pixel_samples=EA_PIXEL_SAMPLES)
    expected = ea[..., :3] + (1.0 - ea[..., 3:]) * np.asarray(question.environment)
    timings["volviz_ea"] = time.perf_counter() - t
    yield total, total
    out.mkdir(parents=True, exist_ok=True)
    result = compare_to_deterministic(np.array(runs_images), expected)
    mean = np.mean(runs_images, axis=0)
    write_check_images(out, {"cycles": mean, "volviz_ea": expected}, result)
    verdict = "PASS: Cycles agrees with volviz_ea within its noise" if result.passed else "FAIL: beyond noise"
    report = {
        "command": "check",
        "method": "emission-absorption: Cycles against the Dr.Jit integrator volviz_ea",
        "passed": result.passed,
        "noise_test": result.as_dict(),
        "effects": effects.describe(),
        "simulated": {"cycles_volume_bounces": effects.cycles_volume_bounces},
        "skipped": [],
        "metrics": compare(mean, expected),
        "spp": spp,
        "runs": runs,
        "timings": timings,
        "outputs": {
            name: str(out / name)
            for name in ("cycles.exr", "volviz_ea.exr", "difference.exr", "t_score.png", "report.md")
        },
    }
    (out / "report.md").write_text(
        "\n".join(
            [
                "# VolViz reference check (emission-absorption)",
                "",
                f"**{verdict}** (false-alarm rate {result.as_dict()['false_alarm_rate']} for the whole check).",
                "",
                f"- image means: one-sample t = {result.global_t:.2f}, bound {result.global_threshold:.2f}",
                f"- {result.tests} block-channel tests (4x4 pixels), Sidak-corrected: |t| bound "
                f"{result.threshold:.2f}, worst {result.worst_t:.2f}, failing {100 * result.failing_fraction:.2f} %",
                "",
                f"{runs} Cycles runs at {spp} samples per pixel against volviz_ea (ray marching at 1/32 voxel, "
                f"{EA_PIXEL_SAMPLES}x{EA_PIXEL_SAMPLES} rays per pixel, composited over the world colour); the "
                "emission style scatters nothing, so no lights are simulated.",
                "",
                f"Time: Cycles {timings['cycles']:.1f} s, volviz_ea {timings['volviz_ea']:.1f} s.",
                "",
                "![Cycles](cycles.png) ![volviz_ea](volviz_ea.png) ![difference x10](difference.png)",
                "",
            ]
        )
    )
    (out / "report.json").write_text(json.dumps(report, indent=2, default=float))
    return report


def _skipped_lines(costs) -> list[str]:
    if not costs:
        return ["Nothing was skipped: the scene calls for every effect Mitsuba can simulate here.", ""]
    return [
        "Effects the scene does not call for, priced with one Mitsuba render each that simulates them "
        "(an image change near the run-to-run noise means the effect contributes nothing here):",
        "",
        "| skipped effect | Mitsuba s per render with it | without (simulated) | image change (RMSE) "
        "| run-to-run RMSE |",
        "|---|---|---|---|---|",
        *[
            f"| {c['effect']} | {c['mitsuba_seconds']:.2f} | {c['simulated_mitsuba_seconds']:.2f} | "
            f"{c['image_change_rmse']:.4f} | {c['run_to_run_rmse']:.4f} |"
            for c in costs
        ],
        "",
    ]


def run_check(scene, spp: int, runs: int, out_dir, mitsuba_reference: ReferenceScene | None = None) -> dict:
    """Render ``runs`` independent Cycles and Mitsuba images, compare within noise, write the
    report (a progress bar on stderr). See ``check_steps``."""
    return run_with_progress(check_steps(scene, spp, runs, out_dir, mitsuba_reference), "check")


def frame_path(pattern: str, frame: int) -> Path:
    """``#`` runs in the pattern become the zero-padded frame (Blender's convention); else _NNNN is appended."""
    if "#" in pattern:
        start = pattern.index("#")
        end = start
        while end < len(pattern) and pattern[end] == "#":
            end += 1
        return Path(pattern[:start] + str(frame).zfill(end - start) + pattern[end:])
    path = Path(pattern)
    return path.with_name(f"{path.stem}_{frame:04d}{path.suffix}")


def render_frames(scene, engine: str, spp: int, frames: list, out: str, legend: bool = False, scale: bool = False):
    """Render ``frames`` of the scene with one engine (``render_engine``, the frame as the
    seed) to ``out`` (``#`` runs become the frame number; several frames without one get
    _NNNN); yields (done, total) per frame, returns (the image paths, seconds per frame).
    ``legend``, ``scale``: lay the colour bar, the scale bar over each frame (as does the
    scene's Legend > In Renders with the bars it shows)."""
    from .legend_overlay import composite_into, legends_for
    from .scene_snapshot import camera_from_blender

    in_renders = scene.volviz_legend.in_renders
    outputs, timings = [], []
    yield 0, len(frames)
    for n, frame in enumerate(frames):
        scene.frame_set(frame)
        t = time.perf_counter()
        with captured_output():  # Blender's and Cycles' log lines, between the progress bar's
            image = render_engine(scene, engine, spp, seed=frame)
        timings.append(time.perf_counter() - t)
        if legend or scale or in_renders:
            bars = (legend or None, scale or None) if legend or scale else (None, None)
            image = composite_into(image, legends_for(scene, camera_from_blender(scene), None, *bars))
        path = frame_path(out, frame) if len(frames) > 1 or "#" in out else Path(out)
        save_image(path, image)
        outputs.append(str(path))
        yield n + 1, len(frames)
    return outputs, timings
