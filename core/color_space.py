"""sRGB, the display colour space, and the scene-linear values VolViz computes in.

Colour maps and the hand-made presets are display colours (what a colour map's
author chose on screen); transfer functions, the preview's LUT and the Cycles
material hold scene-linear values, and images are encoded back to sRGB when
written (``addon.bridge.image_files.save_png``). The conversion is done once, where a
display colour becomes a TF point.
"""

from __future__ import annotations

import numpy as np


def srgb_to_linear(srgb) -> np.ndarray:
    """The inverse sRGB transfer function (IEC 61966-2-1), on [0, 1] (values clipped first)."""
    c = np.clip(np.asarray(srgb, dtype=np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(linear) -> np.ndarray:
    """The sRGB transfer function on [0, 1] (values clipped first)."""
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
