"""Transfer functions: presets, feature bands, log scale, JSON, value statistics."""

import json

import numpy as np
import pytest

from tolerances import FLOAT64_ROUNDING_ABS, TF_BAND_HUE_ABS
from volviz.core import transfer_function as tfm
from volviz.core.errors import VolVizError
from volviz.core.transfer_function import FeatureBand, TransferFunction
from volviz.core.value_statistics import value_statistics
from volviz.core.volume import Volume


@pytest.mark.parametrize("name", list(tfm.PRESET_POINTS))
def test_every_preset_is_valid_and_scales_with_max_extinction(name):
    tf = tfm.preset(name, tfm.PRESET_RANGES.get(name, (0.0, 1.0)), 7.0)
    assert tf.max_extinction == pytest.approx(7.0)
    assert np.all(tf.lut()[:, 3] >= 0)


def test_ct_preset_keeps_air_clear_and_bone_dense():
    tf = tfm.default_for(np.array([-1000.0, 3000.0]), 10.0, "ct_skin_bone")
    assert tf.value_range == tfm.CT_RANGE
    _, sigma = tf.classify(np.array([-1000.0, -500.0, 1500.0]))
    assert sigma[0] == 0.0 and sigma[1] == 0.0 and sigma[2] > 5.0


def test_log_scale_normalises_decades_evenly():
    tf = tfm.preset("grey_ramp", (1e-30, 1e30), 6.0, log_scale=True)
    np.testing.assert_allclose(
        tf.normalise([1e-30, 1.0, 1e30, 0.0, -5.0]), [0.0, 0.5, 1.0, 0.0, 0.0], atol=FLOAT64_ROUNDING_ABS
    )
    with pytest.raises(VolVizError, match="log-scale value range must be > 0"):
        tfm.preset("grey_ramp", (0.0, 1.0), 1.0, log_scale=True)


def test_json_round_trip(tmp_path):
    tf = tfm.preset("mri", (2.0, 900.0), 3.5, log_scale=True)
    assert TransferFunction.from_json(tf.to_json(tmp_path / "tf.json")) == tf


@pytest.mark.parametrize(
    "content, message",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "expected a JSON object"),
        (json.dumps({"value_range": [0, 1]}), "missing or bad"),
        (json.dumps({**tfm.ramp((0, 1), 1.0).as_dict(), "value_range": [1, 0]}), "max > min"),
    ],
)
def test_bad_json_names_the_file(tmp_path, content, message):
    path = tmp_path / "tf.json"
    path.write_text(content)
    with pytest.raises(VolVizError, match=message) as err:
        TransferFunction.from_json(path)
    assert str(path) in str(err.value)


class TestFeatureBands:
    def test_a_band_is_clear_outside_and_constant_inside(self):
        tf = tfm.merge_bands([FeatureBand(0.5, 0.2, hue_scale=0.0, hue_shift=0.0, opacity=0.5)], (0.0, 10.0), 4.0)
        color, sigma = tf.classify(np.array([1.0, 4.5, 5.0, 5.5, 9.0]))
        np.testing.assert_allclose(sigma, [0.0, 2.0, 2.0, 2.0, 0.0], atol=FLOAT64_ROUNDING_ABS)
        np.testing.assert_allclose(color[1:4], [[1.0, 0.0, 0.0]] * 3, atol=FLOAT64_ROUNDING_ABS)  # hue 0 = red

    def test_hue_sweeps_across_the_band(self):
        tf = tfm.merge_bands([FeatureBand(0.5, 0.5, hue_scale=1 / 3, hue_shift=0.0)], (0.0, 1.0), 1.0, size=1001)
        start, end = tf.color_at(np.array([0.25 + 1e-3, 0.75 - 1e-3]))
        np.testing.assert_allclose(start, [1.0, 0.0, 0.0], atol=TF_BAND_HUE_ABS)  # red
        np.testing.assert_allclose(end, [0.0, 1.0, 0.0], atol=TF_BAND_HUE_ABS)  # green (hue 1/3)

    def test_overlapping_bands_add_extinction_and_mix_colour(self):
        red, blue = FeatureBand(0.5, 0.4, 0.0, 0.0, 0.4), FeatureBand(0.5, 0.4, 0.0, 2 / 3, 0.4)
        tf = tfm.merge_bands([red, blue], (0.0, 1.0), 10.0)
        color, sigma = tf.classify(np.array([0.5]))
        assert sigma[0] == pytest.approx(8.0)
        np.testing.assert_allclose(color[0], [0.5, 0.0, 0.5], atol=FLOAT64_ROUNDING_ABS)

    def test_bad_bands_are_refused(self):
        with pytest.raises(VolVizError, match="width > 0"):
            FeatureBand(0.5, 0.0)
        with pytest.raises(VolVizError, match="opacity"):
            FeatureBand(0.5, 0.1, opacity=2.0)


def test_value_statistics_ignore_outliers_and_masked_voxels():
    rng = np.random.default_rng(3)
    data = rng.normal(100.0, 5.0, size=(20, 20, 20)).astype(np.float32)
    data[0, 0, 0] = 1e6  # one hot voxel
    active = np.ones(data.shape, bool)
    active[1, 1, 1] = False
    data[1, 1, 1] = 0.0
    stats = value_statistics(Volume(data, np.eye(4), active=active))
    assert stats.maximum == pytest.approx(1e6)
    low, high = stats.robust_range()
    assert 80 < low < 95 and 105 < high < 120
    assert stats.masked_voxels == 1 and sum(stats.histogram) == data.size - 1
    assert len(stats.sparkline()) == len(stats.histogram)


def test_messages_print_numbers_as_numbers():
    # Ranges computed by numpy (percentiles) reach the messages as numbers, not numpy reprs.
    import numpy as np

    from volviz.core.volume import affine_from_voxel_size

    with pytest.raises(VolVizError) as err:
        TransferFunction((np.float64(0.959171), np.float64(0.5)), ((0.0, (1, 1, 1)), (1.0, (1, 1, 1))), ((0.0, 1.0),))
    assert "0.959171" in str(err.value) and "np." not in str(err.value)
    with pytest.raises(VolVizError) as err:
        affine_from_voxel_size(np.array([0.5, -1.0, 2.0]))
    assert "[0.5, -1.0, 2.0]" in str(err.value) and "np." not in str(err.value)


def test_the_histogram_line_spans_the_tf_range_in_linear_or_log_counts():
    from volviz.core.value_statistics import SPARK, histogram_line

    data = np.concatenate([np.full(900, 0.25), np.full(100, 0.86), [0.0, 1.0]]).reshape(1, 1, -1)
    stats = value_statistics(Volume(data.astype(np.float32), np.eye(4)))
    full = tfm.ramp((0.0, 1.0), 1.0)
    line = histogram_line(stats.fine_counts, stats.fine_range, full, width=10, log_counts=False)
    assert len(line) == 10 and line[2] == SPARK[-1] and line[8] == SPARK[1]  # 100 of 900: one ninth
    log_line = histogram_line(stats.fine_counts, stats.fine_range, full, width=10)
    assert SPARK.index(log_line[8]) > SPARK.index(line[8])  # log counts lift the small peak
    upper = histogram_line(stats.fine_counts, stats.fine_range, tfm.ramp((0.5, 1.0), 1.0), width=10)
    assert upper[7] == SPARK[-1] and set(upper[:7]) == {" "}  # only 0.86 (u = 0.72) is inside
    log_tf = tfm.preset("grey_ramp", (0.1, 1.0), 1.0, log_scale=True)
    log_axis = histogram_line(stats.fine_counts, stats.fine_range, log_tf, width=10, log_counts=False)
    assert log_axis[int(10 * (np.log10(0.25) + 1))] == SPARK[-1]  # 0.25 sits at u = log10(2.5)
