"""Pre-integrated transfer functions (Engel, Kraus and Ertl 2001).

For a ray segment of world length ``ds`` along which the normalised value
runs linearly from ``u_front`` to ``u_back``, the table holds the segment's
emitted colour (premultiplied) and opacity, integrated finely through the
TF. A thin TF feature that falls between two samples at a large step is
still seen. Exact when the field is linear along the segment.
"""

from __future__ import annotations

import numpy as np

from .opacity import opacity_from_optical_depth
from .transfer_function import TransferFunction

TABLE_SIZE = 256
SUBSTEPS = 256  # per segment: finer than the TF's 256-entry table


def preintegration_table(
    tf: TransferFunction, ds: float, size: int = TABLE_SIZE, substeps: int = SUBSTEPS
) -> np.ndarray:
    """(size, size, 4) float32 indexed [front, back]: premultiplied RGB and alpha of a
    segment of ``ds`` metres whose value goes from u = front / (size - 1) to back / (size - 1)."""
    u = np.linspace(0.0, 1.0, size)
    s = (np.arange(substeps) + 0.5) / substeps
    table = np.empty((size, size, 4), dtype=np.float32)
    for f in range(size):
        # u along the segment, for every back value at once: (size, substeps)
        along = u[f] + (u[:, None] - u[f]) * s[None, :]
        sigma = tf.extinction_at(along)
        color = tf.color_at(along)
        tau = sigma * (ds / substeps)
        before = np.cumsum(tau, axis=1) - tau  # optical depth in front of each substep
        weight = np.exp(-before) * opacity_from_optical_depth(tau)
        table[f, :, :3] = np.einsum("bs,bsc->bc", weight, color)
        table[f, :, 3] = opacity_from_optical_depth(tau.sum(axis=1))
    return table
