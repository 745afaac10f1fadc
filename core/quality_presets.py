"""Quality presets (draft, preview, final) and what each costs, from a measured study.

A preset sets the preview's samples per voxel, classification, jitter and the lit
preview's shadow resolution, and the final render's samples per pixel. Its price is read off the last
``volviz study`` on this machine (``study.json``): the preview sweep's curve for
the preset's variant at its samples per voxel (interpolated on log-log axes
between measured points, extrapolated from the end segment beyond them), its
time scaled by the ray length of the volume at hand (longest side in voxels)
against the study's; the Cycles sweep at its samples per pixel. Without a
study, the same arithmetic runs on ``BASELINE_STUDY``, the study in docs/benchmarks.md on
the development machine, and the result says it is an estimate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

STUDY_RECORD = "last_study.json"


@dataclass(frozen=True)
class QualityPreset:
    name: str
    label: str
    samples_per_voxel: float
    classification: str  # 'post' | 'pre' | 'preintegrated' (the panel's Classification)
    jitter: bool
    render_samples: int
    shadow_resolution: int = 64  # the lit preview's transmittance volume

    @property
    def study_variant(self) -> str:
        """The preview sweep's variant these settings are."""
        if self.classification == "preintegrated":
            return "pre-integrated"
        if self.classification == "pre":
            return "pre-classified"
        return "post-classified + jitter" if self.jitter else "post-classified, opacity-corrected"


PRESETS = (
    QualityPreset("draft", "Draft", 0.5, "post", False, 8, 32),
    QualityPreset("preview", "Preview", 2.0, "post", False, 32, 64),
    QualityPreset("final", "Final", 4.0, "preintegrated", False, 128, 128),
)
PRESET_BY_NAME = {p.name: p for p in PRESETS}


@dataclass(frozen=True)
class PresetCost:
    """preview_seconds, preview_rmse : one preview frame of this volume, and the RMSE of the
    study's test image at these settings; render_* : the Cycles sweep at the preset's samples
    (None without a Cycles sweep); source : 'measured' (every figure at a measured point),
    'interpolated' (some between or beyond measured points) or 'estimate' (no study here)."""

    preview_seconds: float
    preview_rmse: float
    render_seconds: float | None
    render_rmse: float | None
    source: str

    def describe(self) -> str:
        text = f"{_seconds(self.preview_seconds)}, RMSE {self.preview_rmse:.1g}"
        if self.render_seconds is not None:
            text += f"; render {_seconds(self.render_seconds)}, RMSE {self.render_rmse:.1g}"
        return f"{text} ({self.source})"


def _seconds(s: float) -> str:
    return f"{s * 1000:.0f} ms" if s < 1 else f"{s:.1f} s"


def _sweep(study: dict, name: str) -> dict | None:
    return next((s for s in study.get("sweeps", ()) if s["name"] == name), None)


def curve_at(points, value: float) -> tuple[float, float, bool]:
    """(seconds, error, exact) at knob ``value`` on a curve of (value, seconds, error) points,
    log-log linear between the neighbours, extrapolated along the nearest end segment."""
    points = sorted(points)
    for v, s, e in points:
        if math.isclose(v, value, rel_tol=1e-9):
            return s, e, True
    if len(points) == 1:
        v, s, e = points[0]
        return s * value / v, e, False
    i = next((k for k, p in enumerate(points) if p[0] > value), len(points))
    i = min(max(i, 1), len(points) - 1)
    (v0, s0, e0), (v1, s1, e1) = points[i - 1], points[i]
    w = (math.log(value) - math.log(v0)) / (math.log(v1) - math.log(v0))

    def log_lerp(a, b):
        a, b = max(a, 1e-12), max(b, 1e-12)
        return math.exp(math.log(a) + w * (math.log(b) - math.log(a)))

    return log_lerp(s0, s1), log_lerp(e0, e1), False


def _points(sweep: dict, variant: str, error: str):
    return [(m["value"], m["seconds"], m["errors"][error]) for m in sweep["measurements"] if m["variant"] == variant]


def preset_cost(preset: QualityPreset, volume_shape, study: dict | None) -> PresetCost | None:
    """What ``preset`` costs for a volume of ``volume_shape`` (None: the study's own volume),
    from ``study`` (a loaded study.json) or, when it has no preview sweep, from BASELINE_STUDY."""
    source_study = study if study is not None and _sweep(study, "preview") is not None else None
    estimate = source_study is None
    source_study = source_study or BASELINE_STUDY
    preview = _sweep(source_study, "preview")
    points = _points(preview, preset.study_variant, "rmse")
    if not points:
        return None
    seconds, rmse, exact = curve_at(points, preset.samples_per_voxel)
    if volume_shape is not None:
        seconds *= max(volume_shape) / source_study["settings"]["size"]["preview_grid"]
    render_seconds = render_rmse = None
    cycles = _sweep(source_study, "cycles")
    if cycles is not None:
        render_seconds, render_rmse, render_exact = curve_at(
            _points(cycles, "path tracing", "rmse"), preset.render_samples
        )
        exact = exact and render_exact
    source = "estimate" if estimate else ("measured" if exact else "interpolated")
    return PresetCost(seconds, rmse, render_seconds, render_rmse, source)


def matching_preset(samples_per_voxel: float, classification: str, jitter: bool) -> str:
    """The name of the preset these panel settings are, or 'custom'."""
    for p in PRESETS:
        if (
            math.isclose(p.samples_per_voxel, samples_per_voxel, rel_tol=1e-6)
            and p.classification == classification
            and p.jitter == bool(jitter)
        ):
            return p.name
    return "custom"


def _study_from_points(machine: str, preview_grid: int, preview: dict, cycles: tuple) -> dict:
    """A study.json-shaped dict from {variant: ((spv, seconds, rmse), ...)} and ((spp, seconds, rmse), ...)."""

    def measurements(variant, points):
        return [{"variant": variant, "value": v, "seconds": t, "errors": {"rmse": e}} for v, t, e in points]

    return {
        "machine": machine,
        "settings": {"size": {"preview_grid": preview_grid}},
        "sweeps": [
            {"name": "preview", "measurements": [m for k, pts in preview.items() for m in measurements(k, pts)]},
            {"name": "cycles", "measurements": measurements("path tracing", cycles)},
        ],
    }


# The preview and Cycles sweeps of the full study in docs/benchmarks.md (`./volviz study`, 2026-12-13) on
# the development machine: Intel Xeon, 2 cores, Mesa llvmpipe (LLVM 15); 128^3 blobs at
# 256^2 pixels; Cycles on 48^3 blobs at 128^2. The fallback when this machine has no study.
# The points stay rows of (knob, seconds, error) as the study printed them (fmt: skip).
BASELINE_STUDY = _study_from_points(
    "Intel Xeon, 2 cores, llvmpipe (the README's study)",
    128,
    {
        "post-classified, opacity-corrected": (
            (0.25, 0.0326, 0.0098953), (0.5, 0.0367, 0.0014904), (1.0, 0.0412, 0.00049464),
            (2.0, 0.0564, 0.00010502), (4.0, 0.1057, 7.5626e-05), (8.0, 0.1735, 7.4864e-05),
        ),
        "pre-classified": (
            (0.25, 0.0546, 0.0079498), (0.5, 0.048, 0.003009), (1.0, 0.0795, 0.0028061),
            (2.0, 0.0872, 0.0028009), (4.0, 0.1457, 0.0028008), (8.0, 0.1758, 0.0028008),
        ),
        "pre-integrated": (
            (0.25, 0.0353, 0.002169), (0.5, 0.0527, 0.00053889), (1.0, 0.0608, 0.00013144),
            (2.0, 0.1096, 4.8813e-05), (4.0, 0.1524, 4.6827e-05), (8.0, 0.2723, 4.8744e-05),
        ),
        "post-classified + jitter": (
            (0.25, 0.0208, 0.0097894), (0.5, 0.0332, 0.0015126), (1.0, 0.0418, 0.00049386),
            (2.0, 0.0642, 0.00010428), (4.0, 0.0989, 7.5578e-05), (8.0, 0.1735, 7.4872e-05),
        ),
    },
    (
        (1, 3.4326, 0.43045), (2, 3.1744, 0.2391), (4, 3.1906, 0.13946), (8, 3.1975, 0.086913),
        (16, 3.1289, 0.055312), (32, 3.3065, 0.037346), (64, 4.4364, 0.025968), (128, 5.0926, 0.018659),
    ),
)  # fmt: skip
