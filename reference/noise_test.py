"""Is the difference of two Monte Carlo renders within their noise?

Each renderer renders the same view K times with independent seeds. Two
Welch t-tests compare them, each at half the false-alarm rate ``alpha``:

* globally: the K per-run image means of one renderer against the other's
  (powerful against a bias everywhere: a density, unit or phase error);
* locally: each block of BLOCK x BLOCK pixels and each channel, with a Sidak
  correction over the blocks, so the whole image raises a false alarm with
  probability alpha / 2 (finds a difference confined to a region).

Blocks where both renderers have no variance must agree exactly (background
seen unobstructed); blocks where only one has are reported as unresolved.
With few runs the t distribution's heavy tails make the local test weak; the
global one stays sharp.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

FALSE_ALARM_RATE = 0.01
BLOCK = 4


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


def compare_within_noise(a_runs, b_runs, alpha: float = FALSE_ALARM_RATE, block: int = BLOCK) -> NoiseComparison:
    """a_runs, b_runs : (K, height, width, channels) independent renders of the same view (K >= 3)."""
    a, b = np.asarray(a_runs, np.float64), np.asarray(b_runs, np.float64)
    # Global: per-run means.
    diff, se, dof = _welch(a.mean(axis=(1, 2, 3)), b.mean(axis=(1, 2, 3)))
    global_threshold = float(stats.t.ppf(1.0 - alpha / 4.0, dof))
    global_t = float(diff / se) if se > 0 else (0.0 if abs(diff) < 1e-9 else float("inf"))
    global_ok = abs(global_t) <= global_threshold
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
    thresholds = stats.t.ppf(1.0 - per_test / 2.0, dof)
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
    )


def compare_to_deterministic(
    runs, reference, alpha: float = FALSE_ALARM_RATE, block: int = BLOCK, tolerance: float = 1e-3
) -> NoiseComparison:
    """Monte Carlo runs (K, height, width, channels) against a deterministic reference image
    (height, width, channels) whose own error is below ``tolerance``: one-sample t tests on
    the per-run means (half the false-alarm rate) and per block and channel (the other half,
    Sidak-corrected). A difference fails only where it is both beyond the noise and beyond
    the reference's own accuracy (a block of nearly constant runs otherwise turns a 1e-6
    quadrature difference into a huge t); blocks where the runs do not vary at all must match
    within ``tolerance``."""
    a = np.asarray(runs, np.float64)
    ref = np.asarray(reference, np.float64)
    k = len(a)
    if k < 3:
        raise ValueError("at least 3 runs are needed to estimate the noise")
    means = a.mean(axis=(1, 2, 3))
    se = means.std(ddof=1) / np.sqrt(k)
    diff = means.mean() - ref.mean()
    global_threshold = float(stats.t.ppf(1.0 - alpha / 4.0, k - 1))
    global_t = float(diff / se) if se > 0 else (0.0 if abs(diff) <= 1e-6 else float("inf"))
    blocks, ref_blocks = _blocks(a, block), _blocks(ref[None], block)[0]
    spread = blocks.var(axis=0, ddof=1)
    noisy = spread > 0
    block_diff = blocks.mean(axis=0) - ref_blocks
    t = np.where(noisy, block_diff / np.sqrt(np.where(noisy, spread, 1.0) / k), 0.0)
    tests = int(noisy.sum())
    per_test = 1.0 - (1.0 - alpha / 2.0) ** (1.0 / max(tests, 1))
    threshold = float(stats.t.ppf(1.0 - per_test / 2.0, k - 1))
    beyond = np.abs(block_diff) > tolerance
    failing = beyond & (~noisy | (np.abs(t) > threshold))
    # The image mean averages the quadrature errors away: held to float32 precision.
    global_ok = abs(global_t) <= global_threshold or abs(diff) <= 1e-4 * max(abs(ref.mean()), 1.0)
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
    )
