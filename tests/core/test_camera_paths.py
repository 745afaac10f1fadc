"""Camera moves (``core.camera_paths``) against their geometry: a turntable keeps the framing,
a path flies at constant speed looking ahead, a move between views starts and ends on them
and turns at a constant rate."""

import math

import numpy as np
import pytest

from tolerances import CAMERA_PX, FLOAT64_ROUNDING_ABS, FLOAT64_ROUNDING_REL
from volviz.core.camera import Camera, look_at
from volviz.core.camera_paths import along_path, between_views, orbit, orbit_angles
from volviz.core.errors import VolVizError

CENTRE = np.array([0.3, -0.2, 0.5])


def test_a_turntable_keeps_the_centre_in_the_same_pixel_at_the_same_distance():
    start = look_at(CENTRE + (1.0, -2.0, 0.7), CENTRE)
    frames = orbit(start, CENTRE, 360.0, 24)
    assert len(frames) == 24
    for m in frames:
        camera = Camera.perspective(m, 64, 48, math.radians(40), 0.1, 10.0)
        np.testing.assert_allclose(camera.project(CENTRE)[0], (32.0, 24.0), atol=CAMERA_PX)
        assert np.linalg.norm(m[:3, 3] - CENTRE) == pytest.approx(
            np.linalg.norm(start[:3, 3] - CENTRE), rel=FLOAT64_ROUNDING_REL
        )
        assert m[2, 3] == pytest.approx(
            start[2, 3], abs=FLOAT64_ROUNDING_ABS
        )  # about the vertical axis: the height stays
    # Frame 6 of 24 is a quarter turn: counter-clockwise seen from above.
    before, after = start[:2, 3] - CENTRE[:2], frames[6][:2, 3] - CENTRE[:2]
    assert math.degrees(math.atan2(after[1], after[0]) - math.atan2(before[1], before[0])) % 360 == pytest.approx(90)


def test_whole_turns_loop_without_a_repeated_frame_and_part_turns_end_on_their_angle():
    np.testing.assert_allclose(np.degrees(orbit_angles(360.0, 4)), [0, 90, 180, 270])
    np.testing.assert_allclose(np.degrees(orbit_angles(90.0, 4)), [0, 30, 60, 90])
    np.testing.assert_allclose(np.degrees(orbit_angles(-720.0, 2)), [0, -360])
    with pytest.raises(VolVizError, match="at least one frame"):
        orbit_angles(90.0, 0)


def test_a_path_is_flown_at_constant_speed_looking_ahead():
    points = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [2, 1, 0], [2, 1, 3]], float)  # a repeated point
    frames = along_path(points, 13)
    eyes = np.array([m[:3, 3] for m in frames])
    np.testing.assert_allclose(eyes[0], points[0])
    np.testing.assert_allclose(eyes[-1], points[-1])
    np.testing.assert_allclose(np.linalg.norm(np.diff(eyes, axis=0), axis=1), 0.5, atol=FLOAT64_ROUNDING_ABS)  # 6 / 12
    np.testing.assert_allclose(-frames[1][:3, 2], [1, 0, 0], atol=FLOAT64_ROUNDING_ABS)  # looking along the first leg
    np.testing.assert_allclose(
        -frames[-2][:3, 2], [0, 0, 1], atol=FLOAT64_ROUNDING_ABS
    )  # up the last (rolled, not broken)
    at_target = along_path(points, 5, target=CENTRE)
    for m in at_target:
        direction = (CENTRE - m[:3, 3]) / np.linalg.norm(CENTRE - m[:3, 3])
        np.testing.assert_allclose(-m[:3, 2], direction, atol=FLOAT64_ROUNDING_ABS)


def test_a_move_between_two_views_starts_and_ends_on_them_and_turns_evenly():
    a = look_at((0, -3, 0), (0, 0, 0))
    b = look_at((3, 0, 0), (0, 0, 0))  # a quarter turn about z
    frames = between_views(a, b, 5)
    np.testing.assert_allclose(frames[0], a, atol=FLOAT64_ROUNDING_ABS)
    np.testing.assert_allclose(frames[-1], b, atol=FLOAT64_ROUNDING_ABS)
    for k, m in enumerate(frames):
        np.testing.assert_allclose(m[:3, :3] @ m[:3, :3].T, np.eye(3), atol=FLOAT64_ROUNDING_ABS)
        forward = -m[:3, 2]
        assert math.degrees(math.atan2(forward[1], forward[0])) % 360 == pytest.approx(90 + 22.5 * k)
        np.testing.assert_allclose(m[:3, 3], (0.75 * k, -3 + 0.75 * k, 0), atol=FLOAT64_ROUNDING_ABS)
