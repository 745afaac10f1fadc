"""An object's ``volviz`` settings and the core transfer function, both ways: the TF the
settings describe (the one source of truth) and the settings a TF, a preset or a label
table writes; ``bulk_edit`` holds the property updates' refresh while many change."""

from __future__ import annotations

from contextlib import contextmanager

from ...core import defaults
from ...core import transfer_function as tfm
from ...core.label_maps import LabelTable
from ...core.transfer_function import FeatureBand, TransferFunction

_bulk = [0]


@contextmanager
def bulk_edit():
    """Inside it, property updates skip the refresh (the caller refreshes once at the end)."""
    _bulk[0] += 1
    try:
        yield
    finally:
        _bulk[0] -= 1


def in_bulk_edit() -> bool:
    return _bulk[0] > 0


def transfer_function_of(settings) -> TransferFunction | LabelTable:
    """The core TF described by an object's ``volviz`` settings (the one source of truth);
    a label map's is its LabelTable (each label's colour and visibility, Max Extinction)."""
    if settings.is_labels:
        return LabelTable(
            tuple((label.label_id, tuple(label.color), label.visible) for label in settings.labels),
            extinction=settings.max_extinction,
        )
    value_range = (settings.value_min, settings.value_max)
    sigma_max = settings.max_extinction
    if settings.use_bands and len(settings.bands):
        bands = [FeatureBand(b.centre, b.width, b.hue_scale, b.hue_shift, b.opacity) for b in settings.bands]
        return tfm.merge_bands(bands, value_range, sigma_max, log_scale=settings.log_scale)
    if not len(settings.color_points) or not len(settings.extinction_points):
        preset = settings.preset if settings.preset in tfm.PRESET_POINTS else defaults.PRESET
        preset += tfm.REVERSED if settings.preset_reversed else ""
        return tfm.preset(preset, value_range, sigma_max, settings.log_scale)
    colors = sorted((p.position, tuple(p.color)) for p in settings.color_points)
    extinction = sorted((p.position, p.extinction) for p in settings.extinction_points)
    return tfm.from_relative(value_range, colors, extinction, sigma_max, settings.log_scale)


def fill_points(settings, colors, relative_extinction) -> None:
    settings.color_points.clear()
    for u, rgb in colors:
        point = settings.color_points.add()
        point.position, point.color = u, rgb
    settings.extinction_points.clear()
    for u, r in relative_extinction:
        point = settings.extinction_points.add()
        point.position, point.extinction = u, r


def apply_preset(settings, name: str) -> None:
    """Fill the settings' points from a preset (``<preset>_r``: its colours reversed) and
    its value range, where it has one."""
    colors, extinction = tfm.preset_points(name)
    with bulk_edit():
        fill_points(settings, colors, extinction)
        settings.use_bands = False
        if tfm.preset_range(name):
            settings.value_min, settings.value_max = tfm.preset_range(name)


def apply_transfer_function(settings, tf: TransferFunction, preset: str = "custom") -> None:
    """Store a core TF in the settings (extinction relative to its maximum)."""
    sigma_max = tf.max_extinction if tf.max_extinction > 0 else 1.0
    with bulk_edit():
        settings.value_min, settings.value_max = tf.value_range
        settings.log_scale = tf.log_scale
        settings.max_extinction = sigma_max
        settings.use_bands = False
        fill_points(settings, tf.color_points, [(u, s / sigma_max) for u, s in tf.extinction_points])
        label_preset(settings, preset)


def label_preset(settings, preset: str = "custom") -> None:
    """Show ``preset`` (or Custom; ``<preset>_r`` as the preset, Reversed) in the panel
    without running the preset callbacks, which would overwrite the points."""
    names = list(tfm.PRESET_POINTS)
    reverse = preset not in names and preset.removesuffix(tfm.REVERSED) in names
    base = preset.removesuffix(tfm.REVERSED) if reverse else preset
    settings["preset"] = names.index(base) if base in names else len(names)  # Custom follows the presets
    settings["preset_reversed"] = reverse
