"""Stereo pairs: a parallel pair of cameras (each moved half the separation along the
camera's own x axis, the projection unchanged, as Blender's multiview "parallel" mode),
and the two ways a pair is written: side by side (left eye on the left) and a red-cyan
anaglyph (red from the left eye, green and blue from the right)."""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera
from .errors import VolVizError


def eyes(camera: Camera, separation: float) -> tuple[Camera, Camera]:
    """(left, right) cameras ``separation`` world units apart."""
    if not (math.isfinite(separation) and separation > 0):
        raise VolVizError(f"a stereo pair needs a separation > 0 (world units), got {separation}", element="stereo")
    out = []
    for side in (-0.5, 0.5):
        shifted = np.array(camera.camera_to_world, dtype=np.float64)
        shifted[:3, 3] += side * separation * shifted[:3, 0]
        out.append(Camera(shifted, camera.projection, camera.width, camera.height))
    return out[0], out[1]


def side_by_side(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    return np.concatenate([left, right], axis=1)


def anaglyph(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Red from the left eye, green and blue from the right (linear values, before encoding)."""
    out = np.array(right, copy=True)
    out[..., 0] = left[..., 0]
    if out.shape[-1] == 4:
        out[..., 3] = np.maximum(left[..., 3], right[..., 3])
    return out
