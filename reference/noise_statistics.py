"""Is the difference of two Monte Carlo renders within their noise?

Each renderer renders the same view K times with independent seeds. Two
t-tests compare them, each at half the false-alarm rate ``alpha``:

* globally: the image means (powerful against a bias everywhere: a density,
  unit, phase or boundary error). The standard error of a renderer's mean
  image mean is pooled from the run-to-run spread of every block of BLOCK x
  BLOCK pixels (``_image_mean``), so its degrees of freedom grow with the
  blocks, not with K - 1: with 3 runs the t bound is about 3, not 14;
* locally: each block and each channel, with a Sidak correction over the
  blocks, so the whole image raises a false alarm with probability alpha / 2
  (finds a difference confined to a region).

Blocks where both renderers have no variance must agree exactly (background
seen unobstructed); blocks where only one has are reported as unresolved.
With few runs the t distribution's heavy tails make the local test weak; the
global one stays sharp. Each comparison states the relative bias of the image
mean that it would detect with probability DETECTION_POWER (``detectable_bias``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.defaults import CHECK_DETECTION_POWER

FALSE_ALARM_RATE = 0.01
BLOCK = 4
# The probability with which a check detects the bias it states as ``detectable_bias``.
DETECTION_POWER = CHECK_DETECTION_POWER


def _t_quantile(q, dof):
    """Student's t quantile (scipy.stats, imported here: it costs seconds to import, and the
    extension's start, the command line's and the library's need none of it)."""
    from scipy import stats

    return stats.t.ppf(q, dof)


@dataclass(frozen=True)
class NoiseComparison:
    passed: bool
    global_t: float
    global_threshold: float
    t: np.ndarray  # (blocks_y, blocks_x, channels) local Welch t statistic
    threshold: float  # median local |t| threshold
    failing_fraction: float
    worst_t: float
    tests: int
    unresolved: int  # blocks where only one renderer's samples varied (not tested locally)
    relative_difference: float = 0.0  # (mean of the first - mean of the second) / |mean of the second|
    detectable_bias: float = float("inf")  # relative bias of the mean detected with DETECTION_POWER

    def as_dict(self) -> dict:
        return {
            "passed": self.passed,
            "global_t": self.global_t,
            "global_threshold": self.global_threshold,
            "local_threshold": self.threshold,
            "local_failing_fraction": self.failing_fraction,
            "local_worst_t": self.worst_t,
            "local_tests": self.tests,
            "false_alarm_rate": FALSE_ALARM_RATE,
            "relative_difference": self.relative_difference,
            "detectable_bias": self.detectable_bias,
            "detection_power": DETECTION_POWER,
        }


def _welch(a: np.ndarray, b: np.ndarray):
    """(difference of means, standard error, degrees of freedom) over axis 0."""
    ka, kb = len(a), len(b)
    var_a, var_b = a.var(axis=0, ddof=1) / ka, b.var(axis=0, ddof=1) / kb
    se = np.sqrt(var_a + var_b)
    with np.errstate(divide="ignore", invalid="ignore"):
        dof = (var_a + var_b) ** 2 / (var_a**2 / (ka - 1) + var_b**2 / (kb - 1))
    dof = np.maximum(np.nan_to_num(dof, nan=1.0, posinf=1e9), min(ka, kb) - 1)
    return a.mean(axis=0) - b.mean(axis=0), se, dof


def _blocks(runs: np.ndarray, block: int) -> np.ndarray:
    k, h, w, c = runs.shape
    hb, wb = h // block, w // block
    return runs[:, : hb * block, : wb * block].reshape(k, hb, block, wb, block, c).mean(axis=(2, 4))


def _image_mean(runs: np.ndarray, block: int) -> tuple[float, float, float]:
    """(mean, variance of that mean, degrees of freedom) of the image mean over K runs
    (K, h, w, c), over the whole blocks of ``block`` x ``block`` pixels (``_blocks``).

    The variance is the sum of each block's run-to-run variance of its mean (channels
    together: a pixel's channels move together, and a blue-noise sampler's neighbouring
    pixels too, where blocks apart are independent), with Satterthwaite's degrees of
    freedom: far more than K - 1 when many blocks vary."""
    k = len(runs)
    blocks = _blocks(runs, block).mean(axis=-1).reshape(k, -1)  # (K, blocks)
    n = blocks.shape[1]
    spread = blocks.var(axis=0, ddof=1) / k  # variance of each block's mean over the runs
    variance = float(spread.sum()) / n**2
    denominator = float(np.sum(spread**2)) / (k - 1)
    dof = float(spread.sum() ** 2 / denominator) if denominator > 0 else float(k - 1)
    return float(blocks.mean()), variance, max(dof, k - 1.0)


def _detectable(se: float, threshold: float, dof: float, mean: float) -> float:
    """The relative bias of a mean ``mean`` that a t test of standard error ``se`` against
    ``threshold`` detects with probability DETECTION_POWER."""
    if se <= 0:
        return 0.0
    power = float(_t_quantile(DETECTION_POWER, dof))
    return (threshold + power) * se / abs(mean) if mean != 0 else float("inf")


def _relative(diff: float, mean: float) -> float:
    return diff / abs(mean) if mean != 0 else (0.0 if diff == 0 else float("inf"))


def compare_within_noise(a_runs, b_runs, alpha: float = FALSE_ALARM_RATE, block: int = BLOCK) -> NoiseComparison:
    """a_runs, b_runs : (K, height, width, channels) independent renders of the same view (K >= 3)."""
    a, b = np.asarray(a_runs, np.float64), np.asarray(b_runs, np.float64)
    # Global: the image means, each one's variance pooled over its blocks (Welch).
    (mean_a, var_a, dof_a), (mean_b, var_b, dof_b) = _image_mean(a, block), _image_mean(b, block)
    diff, se = mean_a - mean_b, np.sqrt(var_a + var_b)
    dof = (var_a + var_b) ** 2 / (var_a**2 / dof_a + var_b**2 / dof_b) if se > 0 else min(dof_a, dof_b)
    global_threshold = float(_t_quantile(1.0 - alpha / 4.0, dof))
    global_t = float(diff / se) if se > 0 else (0.0 if abs(diff) < 1e-9 else float("inf"))
    global_ok = abs(global_t) <= global_threshold
    detectable = _detectable(float(se), global_threshold, dof, mean_b)
    relative = _relative(float(diff), mean_b)
    # Local: blocks, Sidak-corrected.
    blocks_a, blocks_b = _blocks(a, block), _blocks(b, block)
    diff, se, dof = _welch(blocks_a, blocks_b)
    spread_a, spread_b = blocks_a.var(axis=0) > 0, blocks_b.var(axis=0) > 0
    # Only where both renderers' samples vary is the t statistic meaningful: an
    # estimator that returned the same value K times (rare-event tails, e.g. delta
    # tracking in a thin medium) says nothing about its own variance.
    noisy = spread_a & spread_b
    unresolved = spread_a ^ spread_b
    t = np.where(noisy, diff / np.where(noisy, se, 1.0), 0.0)
    tests = int(noisy.sum())
    per_test = 1.0 - (1.0 - alpha / 2.0) ** (1.0 / max(tests, 1))
    thresholds = _t_quantile(1.0 - per_test / 2.0, dof)
    failing = (noisy & (np.abs(t) > thresholds)) | (~spread_a & ~spread_b & (np.abs(diff) > 1e-6))
    return NoiseComparison(
        passed=bool(global_ok and not failing.any()),
        global_t=global_t,
        global_threshold=global_threshold,
        t=t,
        threshold=float(np.median(thresholds[noisy])) if tests else float("inf"),
        failing_fraction=float(failing.mean()),
        worst_t=float(np.abs(t).max(initial=0.0)),
        tests=tests,
        unresolved=int(unresolved.sum()),
        relative_difference=relative,
        detectable_bias=detectable,
    )


def compare_to_deterministic(
    runs,
    reference,
    alpha: float = FALSE_ALARM_RATE,
    block: int = BLOCK,
    tolerance: float = 1e-3,
    samples_per_pixel: int | None = None,
) -> NoiseComparison:
    """Monte Carlo runs (K, height, width, channels) against a deterministic reference image
    (height, width, channels) whose own relative error is below ``tolerance``: one-sample t
    tests on the image mean (half the false-alarm rate; its variance pooled over the blocks,
    ``_image_mean``) and per block and channel (the other half, Sidak-corrected). A block's
    difference fails only where it is both beyond the noise and beyond the reference's own
    accuracy (``tolerance`` of the block's value, at least ABSOLUTE_FLOOR: a block of nearly
    constant runs otherwise turns a 1e-6 quadrature difference into a huge t).

    Blocks where the runs do not vary at all must match within that accuracy, unless
    ``samples_per_pixel`` (of each run) says their samples may all have missed what the
    reference sees there (a sliver of the volume in a block): a difference d is then a
    failure only where no sample hitting it would be as unlikely as a false alarm,
    exp(-d K spp n / v) under the per-test rate (n pixels a block, v the brightest pixel:
    what one sample adds at most)."""
    a = np.asarray(runs, np.float64)
    ref = np.asarray(reference, np.float64)
    k = len(a)
    if k < 3:
        raise ValueError("at least 3 runs are needed to estimate the noise")
    mean, variance, dof = _image_mean(a, block)
    ref_mean = float(_blocks(ref[None], block).mean())
    se, diff = np.sqrt(variance), mean - ref_mean
    global_threshold = float(_t_quantile(1.0 - alpha / 4.0, dof))
    global_t = float(diff / se) if se > 0 else (0.0 if abs(diff) <= 1e-6 else float("inf"))
    blocks, ref_blocks = _blocks(a, block), _blocks(ref[None], block)[0]
    spread = blocks.var(axis=0, ddof=1)
    noisy = spread > 0
    block_diff = blocks.mean(axis=0) - ref_blocks
    t = np.where(noisy, block_diff / np.sqrt(np.where(noisy, spread, 1.0) / k), 0.0)
    tests = int(noisy.sum())
    per_test = 1.0 - (1.0 - alpha / 2.0) ** (1.0 / max(tests, 1))
    threshold = float(_t_quantile(1.0 - per_test / 2.0, k - 1))
    beyond = np.abs(block_diff) > np.maximum(tolerance * np.abs(ref_blocks), ABSOLUTE_FLOOR)
    if samples_per_pixel is not None:
        brightest = max(float(np.abs(a).max(initial=0.0)), float(np.abs(ref).max(initial=0.0)), 1e-30)
        samples = k * samples_per_pixel * block * block
        beyond &= noisy | (np.abs(block_diff) * samples / brightest > -np.log(per_test))
    failing = beyond & (~noisy | (np.abs(t) > threshold))
    # The image mean averages the quadrature errors away: held to float32 precision.
    global_ok = abs(global_t) <= global_threshold or abs(diff) <= FLOAT_PRECISION * abs(ref_mean)
    return NoiseComparison(
        passed=bool(global_ok and not failing.any()),
        global_t=global_t,
        global_threshold=global_threshold,
        t=t,
        threshold=threshold,
        failing_fraction=float(failing.mean()),
        worst_t=float(np.abs(t).max(initial=0.0)),
        tests=tests,
        unresolved=0,
        relative_difference=_relative(diff, ref_mean),
        detectable_bias=max(_detectable(float(se), global_threshold, dof, ref_mean), FLOAT_PRECISION),
    )


# A block of the reference near 0 (the background) is held to this absolute difference.
ABSOLUTE_FLOOR = 1e-5
# The relative precision of an image mean over float32 pixels.
FLOAT_PRECISION = 1e-4
