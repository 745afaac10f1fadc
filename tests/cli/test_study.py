"""``./volviz study --quick`` as a user runs it: every sweep present, with its CSV and plot,
and the errors behave as theory says (more cost, less error where the scheme converges;
the uncorrected opacity scheme equal to the corrected one at one sample per voxel and
wrong elsewhere; SPH mass conserved; Monte Carlo noise falling with samples)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from tolerances import STUDY_NAIVE_AT_ONE_SAMPLE_REL, STUDY_SECOND_ORDER_MIN_RATIO, STUDY_SPH_MASS_ERROR
from volviz.core import quality_presets
from volviz.reference.study_report import load_study

pytestmark = [pytest.mark.slow, pytest.mark.gpu, pytest.mark.cycles, pytest.mark.mitsuba]

SWEEPS = ("preview", "texture", "lighting", "sph", "fe", "cycles", "mitsuba")


@pytest.fixture(scope="module")
def study(volviz, tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    done = volviz("study", "--quick", "--out", out, "--json")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return out, result


def _curve(sweep, variant, metric):
    points = sorted((m.value, m.errors[metric]) for m in sweep.measurements if m.variant == variant)
    return np.array([e for _, e in points])


def test_every_sweep_writes_its_csv_plot_and_summary(study):
    out, result = study
    _, sweeps = load_study(out / "study.json")
    assert [s.name for s in sweeps] == list(SWEEPS)
    summary = (out / "study.md").read_text()
    for sweep in sweeps:
        rows = list(csv.DictReader((out / f"{sweep.name}.csv").open()))
        assert len(rows) == len(sweep.measurements) > 0
        assert all(float(r["seconds"]) > 0 for r in rows)
        assert all(np.isfinite(float(r[name])) for r in rows for name in sweep.metrics)
        assert (out / f"{sweep.name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"## {sweep.title}" in summary
        assert any(r["pareto"] == "1" for r in rows)
    assert result["outputs"]["summary"] == str(out / "study.md")


def test_converging_schemes_err_less_with_every_step_up_in_cost(study):
    out, _ = study
    _, sweeps = load_study(out / "study.json")
    for sweep in sweeps:
        assert sweep.converging, sweep.name
        for variant in sweep.converging:
            errors = _curve(sweep, variant, sweep.theory_metric)
            assert len(errors) >= 3, (sweep.name, variant)
            assert np.all(np.diff(errors) < 0), (sweep.name, variant, errors)


def test_preview_errors_follow_the_theory_of_each_scheme(study):
    out, _ = study
    _, sweeps = load_study(out / "study.json")
    preview = next(s for s in sweeps if s.name == "preview")
    spv = sorted({m.value for m in preview.measurements})
    corrected = _curve(preview, "post-classified, opacity-corrected", "rmse")
    naive = _curve(preview, "post-classified, no opacity correction", "rmse")
    pre = _curve(preview, "pre-classified", "rmse")
    # Second order: halving the step divides the error by about 4 (at least 2.5 here).
    assert np.all(corrected[:-1] / corrected[1:] > STUDY_SECOND_ORDER_MIN_RATIO), corrected
    # The naive scheme is the corrected one at exactly one sample per voxel, and wrong elsewhere.
    one = spv.index(1.0)
    assert naive[one] == pytest.approx(corrected[one], rel=STUDY_NAIVE_AT_ONE_SAMPLE_REL)
    assert naive[-1] > 10 * corrected[-1]
    # Pre-classification converges to another integral: its error stalls at its bias.
    assert pre[-1] > 10 * corrected[-1]


def test_texture_precision_costs_what_its_quantisation_says(study):
    # 16-bit formats (a quantum of 1.5e-5 of the range, half's 2.4e-4 relative) add nothing the
    # step's own error does not swamp; 8 bits (1/255 of the range) leave a floor above
    # float32's converged error. The bytes: 2 and 1 a voxel against 4.
    out, _ = study
    _, sweeps = load_study(out / "study.json")
    texture = next(s for s in sweeps if s.name == "texture")
    exact = _curve(texture, "float 32-bit", "rmse")
    assert np.all(np.diff(exact) < 0)
    for variant, relative in (("normalised 16-bit", 0.01), ("half float (16-bit)", 0.02)):
        np.testing.assert_allclose(_curve(texture, variant, "rmse"), exact, rtol=relative)
    assert _curve(texture, "normalised 8-bit", "rmse")[-1] > 2 * exact[-1]
    mib = {m.variant: m.errors["texture_mib"] for m in texture.measurements}
    assert mib["normalised 16-bit"] == mib["half float (16-bit)"] == mib["float 32-bit"] / 2
    assert mib["normalised 8-bit"] == mib["float 32-bit"] / 4


def test_lighting_sweeps_gradients_and_shadow_resolution_with_their_cost(study):
    out, _ = study
    _, sweeps = load_study(out / "study.json")
    lighting = next(s for s in sweeps if s.name == "lighting")
    central = _curve(lighting, "shaded, central differences", "rmse")
    texture = _curve(lighting, "shaded, gradient texture", "rmse")
    assert len(central) == len(texture) >= 3
    # The texture's gradient (interpolated voxel differences) is not the reference's, but at
    # these steps the step's error dominates: both fall as the step shrinks.
    assert texture[-1] < texture[0] and central[-1] < central[0]
    lit = _curve(lighting, "lit at 4 spv (shadow recompute included)", "rmse")
    assert len(lit) >= 3 and lit[-1] < lit[0]  # a finer shadow volume errs less
    seconds = sorted((m.value, m.seconds) for m in lighting.measurements if m.variant.startswith("lit at 4"))
    assert seconds[-1][1] > seconds[0][1]  # and costs more


def test_resampling_keeps_mass_and_renderers_noise_falls_with_samples(study):
    out, _ = study
    _, sweeps = load_study(out / "study.json")
    by_name = {s.name: s for s in sweeps}
    assert max(m.errors["mass"] for m in by_name["sph"].measurements) < STUDY_SPH_MASS_ERROR
    for name in ("cycles", "mitsuba"):
        sweep = by_name[name]
        spp = np.array(sorted(m.value for m in sweep.measurements))
        rmse = _curve(sweep, "path tracing", "rmse")
        # Monte Carlo: RMSE ~ spp^-1/2 (Mitsuba's independent sampler); Cycles' blue-noise
        # Sobol sequences converge faster at low counts, never faster than 1/spp.
        slope = np.polyfit(np.log(spp), np.log(rmse), 1)[0]
        assert -1.0 < slope < -0.4, (name, slope, rmse)


def test_the_presets_read_the_study_just_run(study):
    out, result = study
    record = json.loads(open(result["outputs"]["presets_record"]).read())
    assert record == json.loads((out / "study.json").read_text())
    costs = [quality_presets.preset_cost(p, None, record) for p in quality_presets.PRESETS]
    assert all(c.source in ("measured", "interpolated") for c in costs)
    draft, preview = costs[0], costs[1]
    assert draft.preview_rmse > preview.preview_rmse


def test_only_one_sweep_and_unknown_names(volviz, tmp_path):
    volviz("study", "--quick", "--only", "fe", "--out", tmp_path)
    assert sorted(p.name for p in tmp_path.glob("*.csv")) == ["fe.csv"]
    done = volviz("study", "--only", "fe,nope", "--out", tmp_path, expect=2)
    assert "unknown sweep 'nope'" in done.stderr
