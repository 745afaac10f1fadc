"""The within-noise comparison: false alarms at the stated rate, and real differences caught."""

import numpy as np

from volviz.reference.noise_statistics import compare_within_noise


def _runs(rng, mean, sigma, k=6, shape=(24, 24, 3)):
    return mean + sigma * rng.standard_normal((k, *shape))


def test_two_renders_of_the_same_thing_pass():
    rng = np.random.default_rng(0)
    false_alarms = sum(not compare_within_noise(_runs(rng, 0.5, 0.1), _runs(rng, 0.5, 0.05)).passed for _ in range(50))
    assert false_alarms <= 3  # expected 1 % of 50; 3 or fewer with probability > 0.99


def test_a_small_bias_is_caught():
    rng = np.random.default_rng(1)
    # 5 % brighter everywhere: a wrong unit factor or density.
    assert not compare_within_noise(_runs(rng, 0.5, 0.02), _runs(rng, 0.525, 0.02)).passed


def test_noise_free_pixels_must_agree_exactly():
    a = np.ones((4, 8, 8, 3))
    b = a.copy()
    assert compare_within_noise(a, b).passed
    b[:, 0:4, 0:4, 0] = 1.01
    assert not compare_within_noise(a, b).passed


def test_runs_against_a_deterministic_reference_pass_within_noise_and_fail_beyond_it():
    from volviz.reference.noise_statistics import compare_to_deterministic

    rng = np.random.default_rng(3)
    truth = rng.uniform(0.2, 0.8, (16, 16, 3))
    truth[:4] = 0.5  # a region every run renders exactly (background): held to the tolerance
    noise = np.where(np.arange(16)[None, :, None, None] >= 4, 0.05, 0.0)  # rows 4.. are noisy
    runs = truth[None] + rng.normal(size=(4, 16, 16, 3)) * noise
    assert compare_to_deterministic(runs, truth).passed
    assert not compare_to_deterministic(runs, truth * 1.1).passed  # a 10 % bias
    shifted = truth.copy()
    shifted[:4] += 0.01  # only the noiseless region differs, beyond the tolerance
    assert not compare_to_deterministic(runs, shifted).passed
