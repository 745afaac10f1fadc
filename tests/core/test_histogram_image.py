"""The TF panel's histogram picture: its bars are NumPy's histogram of every voxel (over the
TF's range, log counts), coloured by the TF, the TF's extinction drawn over them."""

import numpy as np

from volviz.core.histogram_image import BACKGROUND, LINE, bar_heights, histogram_image
from volviz.core.transfer_function import preset
from volviz.core.value_statistics import FINE_BINS, value_statistics
from volviz.core.volume import Volume


def test_the_bars_are_the_datas_histogram_on_a_log_scale():
    data = np.random.default_rng(4).gamma(2.0, 1.0, (40, 40, 40)).astype(np.float32)
    stats = value_statistics(Volume(data, np.eye(4)))
    tf = preset("viridis", (stats.minimum, stats.maximum), 1.0)
    columns = FINE_BINS // 4  # four fine bins a column: the columns are NumPy's bins
    image = histogram_image(stats.fine_counts, stats.fine_range, tf, width=columns, height=60)
    expected, _ = np.histogram(data, bins=columns, range=(stats.minimum, stats.maximum))
    heights = (np.abs(image[..., :3] - BACKGROUND[:3]).sum(axis=-1) > 1e-6).sum(axis=0)
    bars = bar_heights(expected.astype(float), 60)
    line = np.all(image == LINE, axis=-1)
    # Each column: its bar, and the extinction line's pixel (on or above it).
    assert np.all(np.abs(heights - bars) <= line.sum(axis=0))
    assert np.all(line.sum(axis=0) == 1)
    # Every bar pixel off the line has its column's TF colour.
    colours = tf.color_at((np.arange(columns) + 0.5) / columns)
    rows = np.arange(60)[:, None]
    bar = (rows < bars[None, :]) & ~line
    np.testing.assert_allclose(image[bar][:, :3], np.broadcast_to(colours, (60, columns, 3))[bar], atol=1e-6)
