"""Depth of field as Cycles' thin lens draws it, for a renderer that draws through pinholes:
the mean of pinhole views from points spread over the lens's aperture, each view's frustum
sheared so the focus plane stays where the centre view has it (the off-axis frustum of a
stereo eye converging at the focus distance).

A point at view depth d, with the focus at f and an aperture of radius R, is drawn as a
disk of radius R |d - f| / d on the focus plane (similar triangles), as a thin lens draws
it. The aperture's points are a Vogel spiral scaled so that their mean square radius is the
uniform disk's, R^2 / 2: the blur's second moment is the thin lens's exactly, whatever the
number of points (tests/ui/test_registration.py measures it on a voxel, beside Cycles')."""

from __future__ import annotations

import math

import numpy as np

from .camera import Camera
from .errors import VolVizError

APERTURE_SAMPLES = 32  # pinhole views a frame with depth of field is the mean of
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def aperture_points(count: int = APERTURE_SAMPLES) -> np.ndarray:
    """(count, 2) points of the unit disk (a Vogel spiral) whose mean square radius is 1/2,
    the uniform disk's."""
    if count < 1:
        raise VolVizError(f"depth of field needs at least one aperture sample, got {count}", element="aperture")
    n = np.arange(count, dtype=np.float64)
    radius = np.sqrt((n + 0.5) / count)
    radius *= math.sqrt(0.5 / np.mean(radius**2))
    angle = n * GOLDEN_ANGLE
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


def lens_views(camera: Camera, aperture_radius: float, focus_distance: float, count: int = APERTURE_SAMPLES) -> list:
    """The pinhole cameras whose mean is ``camera``'s view with a thin lens of
    ``aperture_radius`` (world units) focused at ``focus_distance`` (along the view axis):
    each moved by a point of the aperture in its own image plane, its projection's off-axis
    terms changed so that the focus plane projects where it did. Perspective cameras only."""
    if camera.is_orthographic:
        raise VolVizError("depth of field is drawn for perspective cameras only", element="camera")
    if not (math.isfinite(aperture_radius) and aperture_radius >= 0):
        raise VolVizError(f"the aperture radius must be finite and >= 0, got {aperture_radius}", element="aperture")
    if not (math.isfinite(focus_distance) and focus_distance > 0):
        raise VolVizError(f"the focus distance must be finite and > 0, got {focus_distance}", element="focus")
    c2w = np.asarray(camera.camera_to_world, dtype=np.float64)
    p = np.asarray(camera.projection, dtype=np.float64)
    views = []
    for dx, dy in aperture_points(count) * aperture_radius:
        moved = c2w.copy()
        moved[:3, 3] += dx * c2w[:3, 0] + dy * c2w[:3, 1]
        sheared = p.copy()
        # A point (x, y, -f) of the focus plane is (x - dx, y - dy, -f) to the moved eye:
        # its NDC x, (P00 x + P02 z) / -z, stays put when P02 loses P00 dx / f.
        sheared[0, 2] -= p[0, 0] * dx / focus_distance
        sheared[1, 2] -= p[1, 1] * dy / focus_distance
        views.append(Camera(moved, sheared, camera.width, camera.height))
    return views
