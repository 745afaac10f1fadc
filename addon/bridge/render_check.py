"""Final renders of a Blender scene (Cycles, Mitsuba, or the preview) and the
check that Cycles and Mitsuba agree within their Monte Carlo noise."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.errors import VolVizError
from ...core.progress import run_with_progress
from ...core.terminal import captured_output
from ...core.transfer_function import TransferFunction
from ...reference.image_metrics import compare
from ...reference.mitsuba_render import render_mitsuba
from ...reference.mitsuba_scene import ReferenceScene
from ...reference.noise_statistics import compare_within_noise
from .cycles_render import CyclesSettings, configure_cycles, render_cycles, unbiased_volumes
from .eevee_render import EeveeSettings, configure_eevee, render_eevee
from .image_files import save_exr, save_image, save_png
from .render_setup import render_with_engine
from .scene_snapshot import emission_question, reference_scene_of, render_effects, volviz_objects

ENGINES = ("cycles", "eevee", "mitsuba", "preview")


def render_engine(
    scene, engine: str, spp: int, seed: int = 0, reference: ReferenceScene | None = None, denoise: bool = False
) -> np.ndarray:
    """(height, width, 3) linear RGB of the scene camera's view with one engine (``denoise``:
    Cycles' frame through OpenImageDenoise, for frames to look at, never for a check)."""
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
    configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=seed, denoise=denoise))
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


MAX_RUNS = defaults.CHECK_MAX_RUNS


def check_steps(scene, *arguments, **options):
    """``_check_steps`` (its arguments) with Cycles' unbiased volumes, whatever the scene is
    saved with (a Draft preset ray-marches), put back when the check ends or is cancelled."""
    with unbiased_volumes(scene):
        return (yield from _check_steps(scene, *arguments, **options))


def _check_steps(
    scene,
    spp: int,
    runs: int,
    out_dir,
    mitsuba_reference: ReferenceScene | None = None,
    detect: float | None = None,
    max_runs: int = MAX_RUNS,
    keep_runs: bool = False,
):
    """The check as a generator: yields (renders done, renders planned) after each render,
    then returns the report (``StopIteration.value``). Nothing is written until every
    render is done, so stopping early (a cancelled operator) leaves no partial output.

    runs : independent runs per renderer (at least 3); with ``detect`` (a relative bias of
        the image mean, 0.01 = 1 %) the fewest: runs are added until the check would detect
        that bias (``NoiseComparison.detectable_bias``) or ``max_runs`` are done.
    mitsuba_reference : ask Mitsuba a different question (tests perturb it to see the check fail).
    keep_runs : write every run's image too (``<renderer>_run_<k>.exr``), for statistics of one's own.
    """
    if runs < 3:
        raise VolVizError("the noise estimate needs at least 3 runs per renderer", element="runs")
    if detect is not None and not 0 < detect < 1:
        raise VolVizError(f"the bias to detect is a fraction in (0, 1), got {detect}", element="detect")
    max_runs = max(max_runs, runs)
    out = Path(out_dir)
    objects = volviz_objects(scene)
    if len(objects) == 1 and objects[0].volviz.style == "emission":
        plan = (runs, detect, max_runs)
        return (yield from emission_check_steps(scene, spp, plan, out, mitsuba_reference, keep_runs))
    reference = reference_scene_of(scene)
    skipped = reference.effects.skipped()
    images = {"cycles": [], "mitsuba": []}
    timings = {"cycles": 0.0, "mitsuba": 0.0}
    result = None
    while _more_runs(len(images["cycles"]), result, runs, detect, max_runs):
        k = len(images["cycles"])
        for n, engine in enumerate(("cycles", "mitsuba")):
            t = time.perf_counter()
            question = mitsuba_reference if engine == "mitsuba" and mitsuba_reference else reference
            images[engine].append(render_engine(scene, engine, spp, seed=k, reference=question))
            timings[engine] += time.perf_counter() - t
            if n == 1 and k + 1 >= runs:
                result = compare_within_noise(np.array(images["cycles"]), np.array(images["mitsuba"]))
            yield 2 * k + n + 1, 2 * _planned(k + 1, result, runs, detect, max_runs) + len(skipped)
    done = len(images["cycles"])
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
                "simulated_mitsuba_seconds": timings["mitsuba"] / done,
                "image_change_rmse": compare(with_effect, images["mitsuba"][0])["rmse"],
                "run_to_run_rmse": noise,
            }
        )
        yield 2 * done + j + 1, 2 * done + len(skipped)
    means = {engine: np.mean(images[engine], axis=0) for engine in images}
    report = _report(
        out,
        "Cycles and Mitsuba",
        "mitsuba",
        means,
        result,
        (spp, done, detect),
        timings,
        reference.effects,
        extra={
            "simulated": {
                "cycles_volume_bounces": reference.effects.cycles_volume_bounces,
                "mitsuba_max_depth": reference.effects.mitsuba_max_depth,
            },
            "skipped": costs,
            "run_images": _write_runs(out, images) if keep_runs else {},
        },
        lines=[
            f"{done} runs per renderer at {spp} samples per pixel; effects {reference.effects.describe()}; "
            f"Cycles volume bounces {reference.effects.cycles_volume_bounces}, Mitsuba max_depth "
            f"{reference.effects.mitsuba_max_depth}.",
            "",
            f"Time: Cycles {timings['cycles']:.1f} s, Mitsuba {timings['mitsuba']:.1f} s.",
            "",
            *_skipped_lines(costs),
        ],
    )
    return report


def _more_runs(done: int, result, runs: int, detect: float | None, max_runs: int) -> bool:
    """Whether a check with ``done`` runs per renderer and comparison ``result`` renders more."""
    if done < runs:
        return True
    if detect is None or done >= max_runs:
        return False
    return result is None or result.detectable_bias > detect  # None: this round's pair is not compared yet


def _planned(done: int, result, runs: int, detect: float | None, max_runs: int) -> int:
    """The runs per renderer a check plans after ``done``: one more while it may add runs."""
    return max(runs, done + (1 if _more_runs(done, result, runs, detect, max_runs) else 0))


EA_PIXEL_SAMPLES = 8  # sub-pixel rays per axis: the reference integrates each pixel's box as the film does


def emission_check_steps(
    scene, spp: int, plan: tuple, out: Path, question: ReferenceScene | None = None, keep_runs: bool = False
):
    """The check for an emission-style volume: Cycles runs against the Dr.Jit
    emission-absorption integrator ``volviz_ea`` (deterministic: ray marching at 1/32 voxel,
    8 x 8 rays per pixel, rendered first), by one-sample t tests (``compare_to_deterministic``).
    ``plan``: (runs, bias to detect or None, most runs), as ``check_steps`` takes them. Same
    outputs as the scattering check, ``volviz_ea.*`` in place of ``mitsuba.*``."""
    from ...core.effects import Effects
    from ...reference.emission_absorption import render_reference
    from ...reference.noise_statistics import compare_to_deterministic

    runs, detect, max_runs = plan
    reference = emission_question(scene)
    question = question or reference
    effects = Effects.for_medium(albedo=0.0, emission=True, environment=max(reference.environment) > 0)
    timings = {"cycles": 0.0, "volviz_ea": 0.0}
    t = time.perf_counter()
    ea = render_reference(question.volume, question.tf, question.camera, pixel_samples=EA_PIXEL_SAMPLES)
    expected = ea[..., :3] + (1.0 - ea[..., 3:]) * np.asarray(question.environment)
    timings["volviz_ea"] = time.perf_counter() - t
    yield 1, 1 + runs
    runs_images, result = [], None
    while _more_runs(len(runs_images), result, runs, detect, max_runs):
        t = time.perf_counter()
        configure_cycles(scene, effects, CyclesSettings(samples=spp, seed=len(runs_images)))
        runs_images.append(render_cycles(scene)[..., :3])
        timings["cycles"] += time.perf_counter() - t
        if len(runs_images) >= runs:
            result = compare_to_deterministic(np.array(runs_images), expected, samples_per_pixel=spp)
        yield 1 + len(runs_images), 1 + _planned(len(runs_images), result, runs, detect, max_runs)
    done = len(runs_images)
    return _report(
        out,
        "Cycles and volviz_ea",
        "volviz_ea",
        {"cycles": np.mean(runs_images, axis=0), "volviz_ea": expected},
        result,
        (spp, done, detect),
        timings,
        effects,
        extra={
            "method": "emission-absorption: Cycles against the Dr.Jit integrator volviz_ea",
            "simulated": {"cycles_volume_bounces": effects.cycles_volume_bounces},
            "skipped": [],
            "run_images": _write_runs(out, {"cycles": runs_images}) if keep_runs else {},
        },
        lines=[
            f"{done} Cycles runs at {spp} samples per pixel against volviz_ea (ray marching at 1/32 voxel, "
            f"{EA_PIXEL_SAMPLES}x{EA_PIXEL_SAMPLES} rays per pixel, composited over the world colour); the "
            "emission style scatters nothing, so no lights are simulated.",
            "",
            f"Time: Cycles {timings['cycles']:.1f} s, volviz_ea {timings['volviz_ea']:.1f} s.",
            "",
        ],
    )


def _write_runs(out: Path, images: dict) -> dict:
    """Each renderer's runs as ``<renderer>_run_<k>.exr``: {renderer: [paths]}."""
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, runs in images.items():
        written[name] = [str(save_exr(out / f"{name}_run_{k}.exr", image)) for k, image in enumerate(runs)]
    return written


def _unresolved_text(unresolved: int) -> str:
    return f"; {unresolved} blocks unresolved (only one renderer's samples varied)" if unresolved else ""


def verdict_of(report: dict) -> str:
    """PASS, FAIL or INCONCLUSIVE (within noise, but short of the power it was asked for)."""
    if not report["passed"]:
        return "FAIL"
    detect = report.get("detect")
    return "INCONCLUSIVE" if detect is not None and report["detectable_bias"] > detect else "PASS"


def _report(out: Path, pair: str, second: str, means: dict, result, run: tuple, timings, effects, extra, lines):
    """Write the check's images, report.md and report.json to ``out``; the report (dict).
    run : (spp, runs per renderer, the bias asked to be detectable or None)."""
    spp, runs, detect = run
    out.mkdir(parents=True, exist_ok=True)
    write_check_images(out, means, result)
    first = means["cycles"]
    noise = result.as_dict()
    report = {
        "command": "check",
        "passed": result.passed,
        "relative_difference": result.relative_difference,
        "detectable_bias": result.detectable_bias,
        "detect": detect,
        "noise_test": noise,
        "effects": effects.describe(),
        **extra,
        "metrics": compare(first, means[second]),
        "spp": spp,
        "runs": runs,
        "resolution": list(first.shape[1::-1]),
        "timings": timings,
        "outputs": {
            name: str(out / name)
            for name in ("cycles.exr", f"{second}.exr", "difference.exr", "t_score.png", "report.md")
        },
    }
    verdict = verdict_of(report)
    report["verdict"] = verdict
    said = {
        "PASS": f"PASS: {pair} agree within noise",
        "FAIL": f"FAIL: {pair} differ beyond noise",
        "INCONCLUSIVE": f"INCONCLUSIVE: {pair} agree within noise, but after {runs} runs the noise hides a bias "
        f"under {100 * result.detectable_bias:.2f} % (asked: {100 * (detect or 0):.2f} %; give more --spp, "
        "--runs or --max-runs)",
    }[verdict]
    (out / "report.md").write_text(
        "\n".join(
            [
                f"# VolViz reference check ({pair})",
                "",
                f"**{said}** (false-alarm rate {noise['false_alarm_rate']} for the whole check).",
                "",
                f"- image means: relative difference {100 * result.relative_difference:+.3f} %, t = "
                f"{result.global_t:.2f}, bound {result.global_threshold:.2f}; a bias of "
                f"{100 * result.detectable_bias:.2f} % is detected with probability {noise['detection_power']:.2f}",
                f"- {result.tests} block-channel tests (4x4 pixels), Sidak-corrected: |t| bound "
                f"{result.threshold:.2f}, worst {result.worst_t:.2f}, failing {100 * result.failing_fraction:.2f} %"
                + (
                    f"; {result.unresolved} blocks unresolved (only one renderer's samples varied)"
                    if result.unresolved
                    else ""
                ),
                "",
                *lines,
                f"![Cycles](cycles.png) ![{second}]({second}.png) ![difference x10](difference.png) "
                "![|t| / threshold](t_score.png)",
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


def run_check(
    scene,
    spp: int,
    runs: int,
    out_dir,
    mitsuba_reference: ReferenceScene | None = None,
    detect: float | None = None,
    max_runs: int = MAX_RUNS,
    keep_runs: bool = False,
) -> dict:
    """Render independent Cycles and Mitsuba (or volviz_ea) images, compare within noise, write
    the report (a progress bar on stderr). See ``check_steps``."""
    steps = check_steps(scene, spp, runs, out_dir, mitsuba_reference, detect, max_runs, keep_runs)
    return run_with_progress(steps, "check")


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


def frame_targets(out: str, frames: list) -> dict:
    """frame -> the image path a render of ``frames`` writes it to: ``#`` runs in ``out`` become
    the zero-padded frame, several frames without one get _NNNN (``frame_path``)."""
    return {f: frame_path(out, f) if len(frames) > 1 or "#" in out else Path(out) for f in frames}


def frame_with_legends(scene, image: np.ndarray, legend: bool = False, scale: bool = False) -> np.ndarray:
    """``image`` with the colour bar (``legend``) and the scale bar (``scale``) laid over it, or
    the bars the scene's Legend > In Renders shows; as it is without either."""
    from .legends import composite_into, legends_for
    from .scene_snapshot import camera_from_blender

    if not (legend or scale or scene.volviz_legend.in_renders):
        return image
    bars = (legend or None, scale or None) if legend or scale else (None, None)
    return composite_into(image, legends_for(scene, camera_from_blender(scene), None, *bars))


def render_frames(
    scene,
    engine: str,
    spp: int,
    frames: list,
    out: str,
    legend: bool = False,
    scale: bool = False,
    denoise: bool = False,
):
    """Render ``frames`` of the scene with one engine (``render_engine``, the frame as the
    seed) to ``out`` (``frame_targets``); yields (done, total) per frame, returns (the image
    paths, seconds per frame rendered). ``out`` None: the frames are kept in memory and returned
    as arrays (the library's ``Scene.render``), (height, width, 3) linear RGB each. ``legend``,
    ``scale``: lay the colour bar, the scale bar over each frame (``frame_with_legends``). With
    the scene's Overwrite off (Blender's Output > Overwrite), a frame already on disk is kept
    and not rendered again."""
    targets = frame_targets(out, frames) if out is not None else dict.fromkeys(frames)
    outputs, timings = [], []
    yield 0, len(frames)
    for n, frame in enumerate(frames):
        path = targets[frame]
        if path is not None and not scene.render.use_overwrite and path.is_file():
            outputs.append(str(path))
            yield n + 1, len(frames)
            continue
        scene.frame_set(frame)
        t = time.perf_counter()
        with captured_output():  # Blender's and Cycles' log lines, between the progress bar's
            image = render_engine(scene, engine, spp, seed=frame, denoise=denoise)
        timings.append(time.perf_counter() - t)
        image = frame_with_legends(scene, image, legend, scale)
        if path is None:
            outputs.append(image)
        else:
            save_image(path, image)
            outputs.append(str(path))
        yield n + 1, len(frames)
    return outputs, timings
