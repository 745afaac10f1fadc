"""The framing camera of an import (``camera.fit_points``): every corner of the box in view,
the box as large as the margin allows."""

import math

import numpy as np
import pytest

from tolerances import CAMERA_FIT_MARGIN_PX, CAMERA_FIT_TOUCH_REL
from volviz.core.camera import FIT_MARGIN, fit_points


def _box(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], float)


@pytest.mark.parametrize(
    "box, direction, size",
    [
        (((0, 0, 0), (0.066, 0.082, 0.05)), (0.6, -1.0, 0.45), (320, 240)),  # an MRI's box, the default view
        (((-5, 3, 12), (-1, 4, 30)), (0.0, -1.0, 0.2), (1920, 1080)),  # a tall thin box, wide frame
        (((0, 0, 0), (1, 1, 1)), (1.0, 1.0, 1.0), (240, 320)),  # a cube seen corner-on, portrait
    ],
)
def test_every_corner_is_in_view_and_the_box_fills_the_frame(box, direction, size):
    corners = _box(*box)
    camera = fit_points(corners, *size, direction=direction, fov_x=math.radians(40))
    px = camera.project(corners)  # (8, 2) pixel coordinates
    w, h = size
    lo, hi = np.array([FIT_MARGIN * w, FIT_MARGIN * h]), np.array([(1 - FIT_MARGIN) * w, (1 - FIT_MARGIN) * h])
    assert np.all(px >= lo - CAMERA_FIT_MARGIN_PX) and np.all(px <= hi + CAMERA_FIT_MARGIN_PX), px
    # As close as it can be: some corner touches the margin's edge (in x or in y).
    touch = np.minimum(np.abs(px - lo), np.abs(px - hi))
    assert touch.min() < CAMERA_FIT_TOUCH_REL * max(size)
