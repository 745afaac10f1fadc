"""Colour maps: the tables VolViz ships are matplotlib's, presets hold them linearised
once, and a preview PNG shows the map's own colours."""

import json

import matplotlib
import numpy as np
import pytest
from PIL import Image

from tolerances import (
    COLOR_MAP_PNG_ABS,
    COLOR_MAP_ROUND_TRIP_ABS,
    COLOR_MAP_TABLE_ABS,
    COOL_TO_WARM_MIDDLE_ABS,
    FLOAT64_ROUNDING_ABS,
    SRGB_CURVE_QUOTED_ABS,
)
from volviz.core import color_maps
from volviz.core import transfer_function as tfm
from volviz.core.color_space import linear_to_srgb, srgb_to_linear
from volviz.core.errors import VolVizError

MATPLOTLIB_NAMES = {
    "gray": "gray",
    "viridis": "viridis",
    "magma": "magma",
    "inferno": "inferno",
    "plasma": "plasma",
    "cividis": "cividis",
    "turbo": "turbo",
    "coolwarm": "coolwarm",
    "rdbu": "RdBu",
}


def _package(name: str) -> np.ndarray:
    return matplotlib.colormaps[name].resampled(256)(np.arange(256))[:, :3]


@pytest.mark.parametrize("name", list(MATPLOTLIB_NAMES))
def test_every_entry_is_matplotlibs(name):
    np.testing.assert_allclose(color_maps.srgb_table(name), _package(MATPLOTLIB_NAMES[name]), atol=COLOR_MAP_TABLE_ABS)
    np.testing.assert_allclose(
        color_maps.srgb_table(name + "_r"), _package(MATPLOTLIB_NAMES[name] + "_r"), atol=COLOR_MAP_TABLE_ABS
    )


def test_the_shipped_maps_are_the_promised_list():
    assert set(color_maps.names()) == set(MATPLOTLIB_NAMES)


@pytest.mark.parametrize("preset, cmap", list(tfm.MAP_PRESETS.items()))
def test_a_presets_points_are_the_map_linearised_once(preset, cmap):
    tf = tfm.preset(preset, (0.0, 1.0), 3.0)
    points = np.array([rgb for _, rgb in tf.color_points])
    np.testing.assert_allclose(linear_to_srgb(points), color_maps.srgb_table(cmap), atol=COLOR_MAP_ROUND_TRIP_ABS)
    reverse = tfm.preset(preset + "_r", (0.0, 1.0), 3.0)
    u = np.linspace(0.0, 1.0, 256)
    np.testing.assert_allclose(reverse.color_at(u), tf.color_at(1.0 - u), atol=FLOAT64_ROUNDING_ABS)
    np.testing.assert_allclose(reverse.extinction_at(u), tf.extinction_at(u))  # extinction kept


def test_the_cool_to_warm_middle_grey_is_displayed_as_the_maps():
    # The middle grey 0.865 is a display value: used as a linear one it would be written as 0.938.
    tf = tfm.preset("cool_to_warm", (0.0, 1.0), 1.0)
    np.testing.assert_allclose(
        linear_to_srgb(tf.color_at(0.5)), _package("coolwarm")[127:129].mean(0), atol=COOL_TO_WARM_MIDDLE_ABS
    )


def test_hand_made_presets_are_display_colours_too():
    tf = tfm.preset("ct_skin_bone", tfm.CT_RANGE, 1.0)
    np.testing.assert_allclose(linear_to_srgb(tf.color_at(0.43)), (0.95, 0.92, 0.85), atol=COLOR_MAP_ROUND_TRIP_ABS)


def test_srgb_round_trip():
    x = np.linspace(0.0, 1.0, 1001)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, atol=FLOAT64_ROUNDING_ABS)
    assert srgb_to_linear(0.5) == pytest.approx(0.214041, abs=SRGB_CURVE_QUOTED_ABS)  # the IEC 61966-2-1 curve


def test_unknown_names_are_refused_naming_the_known_ones():
    with pytest.raises(VolVizError, match="known: .*viridis"):
        tfm.preset("virdis", (0.0, 1.0), 1.0)
    with pytest.raises(VolVizError, match="unknown colour map"):
        color_maps.srgb_table("viridis_r_r")


@pytest.mark.parametrize("preset, cmap", [("viridis", "viridis"), ("turbo_r", "turbo_r"), ("rdbu", "RdBu")])
def test_a_mip_png_of_a_ramp_shows_the_packages_colours(volviz, tmp_path, preset, cmap):
    # A ramp along x whose voxel i holds 1 + i/255: a MIP straight down z with one pixel per
    # voxel column reads value i at pixel column i, which the TF (range 1..2) maps to entry i.
    data = np.broadcast_to((1.0 + np.arange(256) / 255.0)[:, None, None], (256, 4, 4)).astype(np.float32)
    np.save(tmp_path / "ramp.npy", data)
    volviz("import-grid", tmp_path / "ramp.npy", "--out", tmp_path / "ramp.vdb")
    volviz("tf", preset, "--range", "1", "2", "--out", tmp_path / "tf.json")
    assert json.loads((tmp_path / "tf.json").read_text())["value_range"] == [1.0, 2.0]
    volviz(
        "preview", tmp_path / "ramp.vdb", "--tf", tmp_path / "tf.json", "--mode", "mip",
        "--ortho", "256", "--width", "256", "--height", "4", "--view", "0", "0", "1", "--up", "0,1,0",
        "--out", tmp_path / "mip.png",
    )  # fmt: skip
    png = np.asarray(Image.open(tmp_path / "mip.png").convert("RGB"), dtype=np.float64) / 255.0
    expected = _package(cmap)
    for row in png:
        np.testing.assert_allclose(row, expected, atol=COLOR_MAP_PNG_ABS)


@pytest.mark.parametrize("name", list(MATPLOTLIB_NAMES))
def test_a_map_fits_blenders_32_stop_ramp_within_the_stated_bound(name):
    # The TF editor shows a map in a ColorRamp of at most 32 stops (core.color_ramp_fit): the
    # ramp through them, interpolated as Blender's linear ramp does, against every entry, in
    # display values, checked here with numpy's interpolation.
    from tolerances import TF_EDITOR_FIT_SRGB_ABS
    from volviz.core.color_ramp_fit import MAX_RAMP_STOPS, fit_stops

    points = color_maps.color_points(name)
    stops = fit_stops(points)
    assert len(stops) <= MAX_RAMP_STOPS == 32 and stops[0] == points[0] and stops[-1] == points[-1]
    u = np.array([p for p, _ in points])
    su, srgb = np.array([p for p, _ in stops]), np.array([c for _, c in stops])
    ramp = np.stack([np.interp(u, su, srgb[:, c]) for c in range(3)], axis=-1)
    np.testing.assert_allclose(linear_to_srgb(ramp), color_maps.srgb_table(name), atol=TF_EDITOR_FIT_SRGB_ABS)
