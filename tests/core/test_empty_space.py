"""Empty-space skipping marks a brick empty only where no sample inside it can be visible."""

import numpy as np
import pytest
from scipy.ndimage import map_coordinates

from volviz.core import transfer_function as tfm
from volviz.core.empty_space import BRICK, brick_value_ranges, occupancy, skip_distances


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


@pytest.mark.parametrize("shape", [(1, 1, 1), (7, 9, 8), (8, 8, 8), (17, 3, 33), (24, 25, 9), (1, 20, 3)])
def test_brick_ranges_are_those_of_the_brick_and_its_one_voxel_apron(shape):
    """Oracle: each brick's min and max taken directly over its voxels and one voxel
    either side (clamped at the volume's edges), on ragged shapes."""
    data = np.random.default_rng(sum(shape)).standard_normal(shape).astype(np.float32)
    mins, maxs = brick_value_ranges(data)
    bricks = tuple(-(-n // BRICK) for n in shape)
    assert mins.shape == maxs.shape == bricks
    for b in np.ndindex(*bricks):
        box = tuple(slice(max(k * BRICK - 1, 0), min((k + 1) * BRICK + 1, n)) for k, n in zip(b, shape, strict=True))
        assert mins[b] == data[box].min() and maxs[b] == data[box].max(), b


@pytest.mark.parametrize("shape", [(1, 1, 1), (5, 3, 7), (9, 9, 4)])
def test_skip_distance_is_the_chebyshev_distance_to_the_nearest_visible_brick(shape):
    # The ray-marcher jumps over the cube of bricks within d - 1 of an empty brick: d must
    # never exceed the true distance (brute force over every pair of bricks).
    rng = np.random.default_rng(sum(shape))
    for fraction in (0.0, 0.05, 0.3, 1.0):
        visible = (rng.random(shape) < fraction).astype(np.float32)
        d = skip_distances(visible)
        assert d.dtype == np.float32 and d.shape == shape
        idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1).reshape(-1, 3)
        seen = idx[visible.ravel() > 0]
        if not len(seen):
            assert np.all(d == max(shape))  # nothing visible: every jump leaves the grid
            continue
        expected = np.abs(idx[:, None, :] - seen[None, :, :]).max(axis=-1).min(axis=1).reshape(shape)
        np.testing.assert_array_equal(d, expected)
