"""Empty-space skipping marks a brick empty only where no sample inside it can be visible."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from volviz.addon import transfer_function as tfm
from volviz.addon.empty_space import BRICK, brick_value_ranges, occupancy


@pytest.mark.parametrize("seed", range(4))
def test_no_visible_sample_lies_in_an_empty_brick(seed):
    rng = np.random.default_rng(seed)
    shape = tuple(rng.integers(17, 40, size=3))
    data = np.zeros(shape, np.float32)
    for _ in range(6):  # sparse bright spots in an otherwise empty volume
        data[tuple(rng.integers(0, n) for n in shape)] = rng.uniform(0.5, 1.0)
    tf = tfm.from_relative((0.0, 1.0), tfm.GREY, ((0.0, 0.0), (0.05, 0.0), (1.0, 1.0)), 5.0)
    grid = occupancy(*brick_value_ranges(data), tf)
    assert 0 < grid.mean() < 1
    # Random sample points anywhere in the volume box, as the ray-marcher takes them.
    points = rng.uniform(-0.5, np.asarray(shape) - 0.5, size=(200_000, 3))
    _, sigma = tf.classify(map_coordinates(data, points.T, order=1, mode="nearest"))
    bricks = np.clip(((points + 0.5) / BRICK).astype(int), 0, np.asarray(grid.shape) - 1)
    empty = grid[tuple(bricks.T)] == 0
    assert empty.any()
    assert np.all(sigma[empty] == 0.0)


def test_a_tf_without_zero_extinction_leaves_nothing_empty():
    data = np.zeros((32, 32, 32), np.float32)
    assert occupancy(*brick_value_ranges(data), tfm.constant((0.0, 1.0), 2.0)).min() == 1.0
