"""Opacity and extinction conversions, computed stably.

Extinction sigma carries 1/metre; optical depth ``tau = sigma * ds`` is
dimensionless. A transfer function may also be given as opacity ``a0`` per
reference step ``ds0``; then ``sigma = -log(1 - a0) / ds0`` and the opacity
of any other step is the corrected ``1 - (1 - a0)^(ds / ds0)``.
"""

from __future__ import annotations

import numpy as np


def opacity_from_optical_depth(tau):
    """``1 - exp(-tau)`` without cancellation for small tau; exactly 1 for tau = inf."""
    return -np.expm1(-np.asarray(tau, dtype=np.float64))


def extinction_from_opacity(alpha, ds0):
    """sigma (1/m) that gives opacity ``alpha`` over a step of ``ds0`` metres.

    alpha = 1 gives inf (fully opaque), alpha = 0 gives 0.
    """
    alpha = np.clip(np.asarray(alpha, dtype=np.float64), 0.0, 1.0)
    with np.errstate(divide="ignore"):
        return -np.log1p(-alpha) / ds0


def corrected_opacity(alpha, ds, ds0):
    """Opacity of a step ``ds`` given opacity ``alpha`` per reference step ``ds0``.

    ``1 - (1 - alpha)^(ds/ds0)`` evaluated as ``-expm1(log1p(-alpha) * ds/ds0)``:
    exact at alpha = 0 (gives 0) and alpha = 1 (gives 1 for ds > 0), no
    cancellation for tiny alpha or tiny ds.
    """
    alpha = np.clip(np.asarray(alpha, dtype=np.float64), 0.0, 1.0)
    ratio = np.asarray(ds, dtype=np.float64) / ds0
    with np.errstate(divide="ignore", invalid="ignore"):
        log_t = np.log1p(-alpha) * ratio
    # 0 * log(0) (alpha = 1, ds = 0) is a step of no length: opacity 0.
    log_t = np.where(ratio == 0, 0.0, log_t)
    return -np.expm1(log_t)
