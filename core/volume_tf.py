"""The transfer function a volume gets when none is given: a preset over the data's robust
range (or the preset's own), a microscope channel in its own colour, a log scale over the
decades of the positive values. bpy-free: an import, the preview and the library agree."""

from __future__ import annotations

import numpy as np

from . import defaults
from .errors import VolVizError
from .transfer_function import TransferFunction, default_extinction, preset_range
from .transfer_function import preset as preset_tf
from .value_statistics import value_statistics
from .volume import Volume


def default_transfer_function(
    volume: Volume, preset: str = defaults.PRESET, statistics=None, log_scale: bool = False
) -> TransferFunction:
    """The preset over the data's robust range (or the preset's own range), dense
    enough to show structure across the volume. ``statistics``: the volume's
    ``value_statistics`` when the caller has them already. ``log_scale``: over log10 of the
    values, the range of the positive ones (``log_range``)."""
    extent = float(np.ptp(volume.world_corners(), axis=0).max())
    if log_scale:
        value_range = log_range(volume)
    else:
        value_range = preset_range(preset) or (statistics or value_statistics(volume)).robust_range()
    color = getattr(volume, "channel_color", None)  # a cloud's stored bricks are no channel
    if color is not None and preset == defaults.PRESET:
        # A microscope channel in its own colour (DAPI blue, GFP green), its extinction a ramp: as
        # Fiji and napari show a channel, the channels adding up in the preview.
        return channel_tf(value_range, default_extinction(extent), color, log_scale)
    return preset_tf(preset, value_range, default_extinction(extent), log_scale)


def channel_tf(value_range, sigma_max: float, color, log_scale: bool = False) -> TransferFunction:
    """A channel's TF: its colour throughout, extinction rising from 0 at Min to ``sigma_max``."""
    return TransferFunction(
        tuple(value_range),
        ((0.0, tuple(color)), (1.0, tuple(color))),
        ((0.0, 0.0), (1.0, float(sigma_max))),
        log_scale,
    )


# The share of positive values below a log-scale TF's Min (the rest of the range up to the largest).
LOG_RANGE_PERCENTILE = 1.0


def log_range(volume: Volume) -> tuple[float, float]:
    """A log-scale TF's range: from the LOG_RANGE_PERCENTILE-th percentile of the field's
    positive values to its largest (a density spanning decades: the diffuse gas to the
    densest clump); refused for a field with no positive value."""
    data = volume.data if volume.active is None else volume.data[volume.active]
    positive = data[data > 0]
    if positive.size == 0:
        raise VolVizError("a log scale needs positive values; the field has none", element=volume.field_name)
    lo, hi = float(np.percentile(positive, LOG_RANGE_PERCENTILE)), float(positive.max())
    return (lo, hi) if hi > lo else (hi / 10.0, hi)
