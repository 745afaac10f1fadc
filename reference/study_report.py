"""What accuracy costs in time: the records of a quality study and their report.

A study sweeps quality knobs (preview samples per voxel, resampling grid
resolution, samples per pixel, ...) against a converged reference. Each sweep
holds one ``Measurement`` per (variant, knob value): seconds and named errors.
This module writes a sweep as CSV, plots error against time on log-log axes
with the Pareto front marked, and summarises the study in markdown; the
sweeps themselves run in ``cli/quality_study.py``. No bpy here.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

STUDY_FILE = "study.json"


@dataclass(frozen=True)
class Measurement:
    """One setting of one knob: ``value`` of the knob, wall and process CPU seconds, errors by name."""

    variant: str
    value: float
    seconds: float
    cpu_seconds: float
    errors: dict


@dataclass
class Sweep:
    """name : short id (``--only NAME``, file names); knob : what ``value`` is;
    metrics : error name -> what it measures; primary : the metric plotted and summarised;
    reference : what the errors are measured against; converging : variants whose
    ``converging_metric`` (default: the primary) theory says must fall as the knob buys more
    time, until the input's own error floor; setup : the input, in words."""

    name: str
    title: str
    knob: str
    metrics: dict
    primary: str
    reference: str
    setup: str
    converging: tuple = ()
    converging_metric: str | None = None
    measurements: list = field(default_factory=list)

    @property
    def theory_metric(self) -> str:
        return self.converging_metric or self.primary

    def variants(self) -> list[str]:
        return list(dict.fromkeys(m.variant for m in self.measurements))

    def of(self, variant: str) -> list[Measurement]:
        return sorted((m for m in self.measurements if m.variant == variant), key=lambda m: m.value)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["converging"] = list(self.converging)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Sweep:
        d = dict(d)
        d["measurements"] = [Measurement(**m) for m in d["measurements"]]
        d["converging"] = tuple(d.get("converging", ()))
        return cls(**d)


def pareto_front(measurements) -> list:
    """The measurements no other beats on both time and primary error (ascending time).

    ``measurements``: (seconds, error, item) triples; returns the items."""
    front, best = [], math.inf
    for _seconds, error, item in sorted(measurements, key=lambda t: (t[0], t[1])):
        if error < best:
            front.append(item)
            best = error
    return front


def sweep_front(sweep: Sweep) -> list[Measurement]:
    return pareto_front((m.seconds, m.errors[sweep.primary], m) for m in sweep.measurements)


def write_csv(sweep: Sweep, path) -> Path:
    path = Path(path)
    front = {id(m) for m in sweep_front(sweep)}
    names = list(sweep.metrics)
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["variant", sweep.knob, "seconds", "cpu_seconds", *names, "pareto"])
        for variant in sweep.variants():
            for m in sweep.of(variant):
                writer.writerow(
                    [variant, f"{m.value:g}", f"{m.seconds:.6g}", f"{m.cpu_seconds:.6g}"]
                    + [f"{m.errors[n]:.6g}" for n in names]
                    + [int(id(m) in front)]
                )
    return path


def plot_sweep(sweep: Sweep, path) -> Path | None:
    """Error against time, log-log, one line per variant, the Pareto front marked; None
    (and nothing written) where matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=100)
    for variant in sweep.variants():
        points = sweep.of(variant)
        ax.plot(
            [m.seconds for m in points], [_positive(m.errors[sweep.primary]) for m in points], "o-", label=variant, ms=4
        )
        for m in points[:: max(1, len(points) // 4)]:
            ax.annotate(f"{m.value:g}", (m.seconds, _positive(m.errors[sweep.primary])), fontsize=7, alpha=0.7)
    front = sweep_front(sweep)
    ax.plot(
        [m.seconds for m in front],
        [_positive(m.errors[sweep.primary]) for m in front],
        "k--",
        lw=1.5,
        alpha=0.6,
        label="Pareto front",
    )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("seconds (wall, minimum of repeats)")
    ax.set_ylabel(f"{sweep.primary}: {sweep.metrics[sweep.primary]}", fontsize=8)
    ax.set_title(f"{sweep.title} (labels: {sweep.knob})", fontsize=10)
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def _positive(value: float) -> float:
    """Log axes cannot show an exact 0: draw it at the float32 resolution."""
    return max(float(value), 1e-9)


def summary_markdown(sweeps: list[Sweep], machine: str, plots: dict) -> str:
    lines = [
        "# VolViz quality study",
        "",
        f"Machine: {machine}.",
        "",
        "Each row: a knob setting on the Pareto front of its sweep (no other setting is both "
        "faster and more accurate). Seconds are wall time, minimum of the repeats after an "
        "untimed warm-up run.",
        "",
    ]
    for sweep in sweeps:
        lines += [f"## {sweep.title}", "", f"Input: {sweep.setup}", "", f"Reference: {sweep.reference}", ""]
        lines += [f"- `{name}`: {text}" for name, text in sweep.metrics.items()]
        lines.append("")
        if sweep.name in plots and plots[sweep.name]:
            lines += [f"![{sweep.title}]({Path(plots[sweep.name]).name})", ""]
        names = list(sweep.metrics)
        lines.append(f"| variant | {sweep.knob} | seconds | " + " | ".join(names) + " |")
        lines.append("|---|---|---|" + "---|" * len(names))
        for m in sweep_front(sweep):
            errors = " | ".join(f"{m.errors[n]:.3g}" for n in names)
            lines.append(f"| {m.variant} | {m.value:g} | {m.seconds:.4g} | {errors} |")
        lines.append("")
    return "\n".join(lines)


def save_study(sweeps: list[Sweep], out, machine: str, settings: dict) -> dict:
    """Write every sweep's CSV and plot, ``study.md`` and ``study.json`` into ``out``;
    returns the paths by kind."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csvs, plots = {}, {}
    for sweep in sweeps:
        csvs[sweep.name] = str(write_csv(sweep, out / f"{sweep.name}.csv"))
        plot = plot_sweep(sweep, out / f"{sweep.name}.png")
        plots[sweep.name] = str(plot) if plot else None
    (out / "study.md").write_text(summary_markdown(sweeps, machine, plots))
    study = {"machine": machine, "settings": settings, "sweeps": [s.as_dict() for s in sweeps]}
    (out / STUDY_FILE).write_text(json.dumps(study, indent=1))
    return {"csv": csvs, "plots": plots, "summary": str(out / "study.md"), "study": str(out / STUDY_FILE)}


def load_study(path) -> tuple[dict, list[Sweep]]:
    """(the study's header: machine, settings; its sweeps) from a ``study.json``."""
    study = json.loads(Path(path).read_text())
    return {k: v for k, v in study.items() if k != "sweeps"}, [Sweep.from_dict(s) for s in study["sweeps"]]
