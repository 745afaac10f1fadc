"""The end-to-end slice of `make demo`, at a small size."""

import json
import math

import pytest

from tolerances import (
    CYCLES_VS_MITSUBA_MEAN_SIGMAS,
    CYCLES_VS_MITSUBA_NOISE_RATIO,
    PREVIEW_VS_CYCLES_NOISE_RATIO,
    PREVIEW_VS_REFERENCE_MAX,
    PREVIEW_VS_REFERENCE_RMSE,
)

pytestmark = [pytest.mark.gpu, pytest.mark.cycles, pytest.mark.mitsuba]

RESOLUTION = 96


@pytest.fixture(scope="module")
def report(addon, gpu_info, tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    return addon.cli.demo.run_demo(out, grid_size=32, resolution=RESOLUTION, samples=32), out


def test_writes_every_output(report):
    result, out = report
    for name in (
        "preview.png",
        "cycles_emission.png",
        "cycles.png",
        "mitsuba.png",
        "side_by_side.png",
        "report.md",
        "blobs.vdb",
        "demo.blend",
        "report.json",
    ):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "report.json").read_text())["metrics"] == result["metrics"]


def test_preview_agrees_with_the_cpu_reference(report):
    m = report[0]["metrics"]["preview_vs_cpu_reference"]
    assert m["max_abs"] < PREVIEW_VS_REFERENCE_MAX and m["rmse"] < PREVIEW_VS_REFERENCE_RMSE


def test_the_default_look_is_the_same_in_the_preview_and_in_cycles(report):
    """F12 with the VolViz engine (deterministic) against Cycles with the emission style over
    the same world: the difference is Cycles' own noise, sigma = (seed-to-seed RMSE) / sqrt 2."""
    m = report[0]["metrics"]
    sigma = m["cycles_emission_seed0_vs_seed1"]["rmse"] / math.sqrt(2)
    assert sigma > 0
    assert m["preview_vs_cycles_emission"]["rmse"] < PREVIEW_VS_CYCLES_NOISE_RATIO * sigma
    diff = abs(m["preview_vs_cycles_emission"]["mean_a"] - m["preview_vs_cycles_emission"]["mean_b"])
    assert diff < CYCLES_VS_MITSUBA_MEAN_SIGMAS * sigma * math.sqrt(1 / (RESOLUTION * RESOLUTION))


def test_cycles_and_mitsuba_agree_within_monte_carlo_noise(report):
    m = report[0]["metrics"]
    noise = m["mitsuba_seed0_vs_seed1"]["rmse"]
    assert noise > 0
    assert m["cycles_vs_mitsuba"]["rmse"] < CYCLES_VS_MITSUBA_NOISE_RATIO * noise
    # Per-pixel sigma ~ noise / sqrt(2); a difference of two means over N values has sigma * sqrt(2 / N).
    n_values = RESOLUTION * RESOLUTION  # channels are correlated: count pixels only
    mean_sigma = noise / math.sqrt(2) * math.sqrt(2 / n_values)
    diff = abs(m["cycles_vs_mitsuba"]["mean_a"] - m["cycles_vs_mitsuba"]["mean_b"])
    assert diff < CYCLES_VS_MITSUBA_MEAN_SIGMAS * mean_sigma


def test_scattering_effects_follow_the_scene(report):
    assert report[0]["effects"] == {"emission": False, "scattering": "single", "environment": True}
