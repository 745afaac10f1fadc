"""The quality study's records (Pareto front, CSV, summary) and the presets' cost arithmetic,
without Blender: each against hand-made curves with known answers."""

from __future__ import annotations

import csv
import math

import pytest

from tolerances import QUALITY_CURVE_REL
from volviz.core import quality_presets as qp
from volviz.reference import study_report as sr


def _sweep(points, name="preview", variant="post-classified, opacity-corrected"):
    sweep = sr.Sweep(
        name=name,
        title="t",
        knob="samples per voxel",
        metrics={"rmse": "r", "max": "m"},
        primary="rmse",
        reference="ref",
        setup="setup",
    )
    for value, seconds, error in points:
        sweep.measurements.append(sr.Measurement(variant, value, seconds, seconds, {"rmse": error, "max": 2 * error}))
    return sweep


def test_pareto_front_keeps_exactly_the_undominated_points():
    # (seconds, error): b is dominated by a (slower and worse), d by c; e is the fastest.
    points = [(1.0, 0.5, "a"), (2.0, 0.6, "b"), (3.0, 0.1, "c"), (4.0, 0.1, "d"), (0.5, 0.9, "e")]
    assert sr.pareto_front(points) == ["e", "a", "c"]


def test_csv_has_every_measurement_and_marks_the_front(tmp_path):
    # 2 spv is both slower and worse than 4 spv (a noisy timing): off the front.
    sweep = _sweep([(1, 0.01, 0.1), (2, 0.02, 0.05), (4, 0.015, 0.03)])
    rows = list(csv.DictReader(sr.write_csv(sweep, tmp_path / "s.csv").open()))
    assert [r["samples per voxel"] for r in rows] == ["1", "2", "4"]
    assert [r["pareto"] for r in rows] == ["1", "0", "1"]
    assert float(rows[1]["max"]) == pytest.approx(0.1)


def test_study_round_trips_through_json_and_the_summary_names_every_sweep(tmp_path):
    sweeps = [_sweep([(1, 0.01, 0.1), (2, 0.02, 0.02)]), _sweep([(16, 1.0, 0.2)], name="cycles")]
    paths = sr.save_study(sweeps, tmp_path, "test machine", {"quick": True})
    header, loaded = sr.load_study(paths["study"])
    assert header["machine"] == "test machine"
    assert [s.name for s in loaded] == ["preview", "cycles"]
    assert loaded[0].measurements == sweeps[0].measurements
    text = (tmp_path / "study.md").read_text()
    assert "test machine" in text and text.count("| variant |") == 2


def test_curve_interpolation_is_exact_on_a_power_law():
    # error = 0.1 value^-2, seconds = 0.01 value: log-log linear, so interpolation and
    # extrapolation along the end segment are exact.
    points = [(v, 0.01 * v, 0.1 * v**-2) for v in (0.5, 1.0, 2.0, 8.0)]
    for value in (0.5, 0.7, 3.0, 8.0, 16.0, 0.25):
        seconds, error, exact = qp.curve_at(points, value)
        assert seconds == pytest.approx(0.01 * value, rel=QUALITY_CURVE_REL)
        assert error == pytest.approx(0.1 * value**-2, rel=QUALITY_CURVE_REL)
        assert exact == any(math.isclose(value, v) for v, _, _ in points)


def _study(preview_points, cycles_points=None, grid=64):
    sweeps = [
        {
            "name": "preview",
            "measurements": [
                {"variant": "post-classified, opacity-corrected", "value": v, "seconds": s, "errors": {"rmse": e}}
                for v, s, e in preview_points
            ],
        },
    ]
    if cycles_points:
        sweeps.append(
            {
                "name": "cycles",
                "measurements": [
                    {"variant": "path tracing", "value": v, "seconds": s, "errors": {"rmse": e}}
                    for v, s, e in cycles_points
                ],
            }
        )
    return {"settings": {"size": {"preview_grid": grid}}, "sweeps": sweeps}


def test_preset_cost_reads_the_study_and_scales_time_by_ray_length():
    preview = qp.PRESET_BY_NAME["preview"]  # 2 spv, post, no jitter, 32 render samples
    study = _study([(1.0, 0.01, 0.004), (2.0, 0.02, 0.001)], [(16, 1.0, 0.1), (32, 2.0, 0.07)])
    cost = qp.preset_cost(preview, None, study)
    assert (cost.preview_seconds, cost.preview_rmse, cost.source) == (0.02, 0.001, "measured")
    assert (cost.render_seconds, cost.render_rmse) == (2.0, 0.07)
    # A volume twice as long along its longest side: rays twice as long, twice the time.
    assert qp.preset_cost(preview, (128, 40, 20), study).preview_seconds == pytest.approx(0.04)
    # Between measured points it says so.
    assert qp.preset_cost(qp.PRESET_BY_NAME["draft"], None, study).source == "interpolated"


def test_without_a_study_the_presets_are_estimates_from_the_baseline():
    costs = [qp.preset_cost(p, (128, 128, 128), None) for p in qp.PRESETS]
    assert all(c is not None and c.source == "estimate" for c in costs)
    # More samples cost more and (on the baseline's converging curve) err less.
    assert costs[0].preview_seconds < costs[1].preview_seconds
    assert costs[0].preview_rmse > costs[1].preview_rmse
    assert "estimate" in costs[0].describe()


def test_panel_settings_name_their_preset_or_custom():
    for p in qp.PRESETS:
        assert qp.matching_preset(p.samples_per_voxel, p.classification, p.jitter) == p.name
    assert qp.matching_preset(3.0, "post", False) == "custom"
    assert qp.matching_preset(2.0, "post", True) == "custom"
