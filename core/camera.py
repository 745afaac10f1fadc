"""Camera math shared by the preview, the CPU reference, Cycles and Mitsuba.

A Camera is a camera-to-world matrix (Blender's convention: the camera looks
along its local -Z with +Y up) and an OpenGL projection matrix (clip space
from camera space, NDC in [-1, 1]^3), plus the image size in pixels.
Pixel coordinates are continuous, origin at the top-left corner of the
image, x to the right, y down; pixel (c, r) has its centre at (c + 1/2, r + 1/2).
Images are arrays (height, width, channels) with row 0 at the top.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import VolVizError


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world 4x4 for a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    back = eye - target
    if np.linalg.norm(back) == 0:
        raise VolVizError("camera eye and target coincide", element="camera")
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-12:
        raise VolVizError("camera up vector is parallel to the view direction", element="camera")
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    return m


def perspective_matrix(fov_x: float, aspect: float, clip_start: float, clip_end: float, shift=(0.0, 0.0)) -> np.ndarray:
    """OpenGL projection with horizontal field of view ``fov_x`` (radians).

    aspect : width / height. shift : lens shift in NDC units (x, y).
    """
    sx = 1.0 / math.tan(fov_x / 2.0)
    n, f = clip_start, clip_end
    return np.array(
        [
            [sx, 0.0, shift[0], 0.0],
            [0.0, sx * aspect, shift[1], 0.0],
            [0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)],
            [0.0, 0.0, -1.0, 0.0],
        ]
    )


def orthographic_matrix(
    width: float, aspect: float, clip_start: float, clip_end: float, shift=(0.0, 0.0)
) -> np.ndarray:
    """OpenGL orthographic projection showing ``width`` world units across."""
    n, f = clip_start, clip_end
    height = width / aspect
    return np.array(
        [
            [2.0 / width, 0.0, 0.0, shift[0]],
            [0.0, 2.0 / height, 0.0, shift[1]],
            [0.0, 0.0, -2.0 / (f - n), -(f + n) / (f - n)],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


@dataclass(frozen=True)
class Camera:
    """camera_to_world : (4, 4) float64; projection : (4, 4) float64 OpenGL;
    width, height : image size in pixels."""

    camera_to_world: np.ndarray
    projection: np.ndarray
    width: int
    height: int

    def __post_init__(self):
        for name in ("camera_to_world", "projection"):
            m = np.asarray(getattr(self, name), dtype=np.float64)
            if m.shape != (4, 4) or not np.all(np.isfinite(m)):
                raise VolVizError(f"{name} must be a finite 4x4 matrix", element="camera")
            object.__setattr__(self, name, m)
        if self.width < 1 or self.height < 1:
            raise VolVizError(f"image size must be >= 1x1, got {self.width}x{self.height}", element="camera")

    @classmethod
    def perspective(cls, camera_to_world, width, height, fov_x, clip_start=0.01, clip_end=1000.0, shift=(0.0, 0.0)):
        """shift : lens shift in NDC units (Blender's shift_x, shift_y times 2, y times width / height)."""
        return cls(
            camera_to_world, perspective_matrix(fov_x, width / height, clip_start, clip_end, shift), width, height
        )

    @classmethod
    def orthographic(
        cls, camera_to_world, width, height, ortho_width, clip_start=0.01, clip_end=1000.0, shift=(0.0, 0.0)
    ):
        return cls(
            camera_to_world,
            orthographic_matrix(ortho_width, width / height, clip_start, clip_end, shift),
            width,
            height,
        )

    @property
    def is_orthographic(self) -> bool:
        return self.projection[3, 3] == 1.0

    @property
    def fov_x(self) -> float:
        """Horizontal field of view (radians) of a perspective camera."""
        return 2.0 * math.atan(1.0 / self.projection[0, 0])

    @property
    def ortho_width(self) -> float:
        return 2.0 / self.projection[0, 0]

    @property
    def view_matrix(self) -> np.ndarray:
        return np.linalg.inv(self.camera_to_world)

    @property
    def view_projection(self) -> np.ndarray:
        return self.projection @ self.view_matrix

    def pixel_to_ndc(self, px, py):
        return 2.0 * np.asarray(px) / self.width - 1.0, 1.0 - 2.0 * np.asarray(py) / self.height

    def project(self, points) -> np.ndarray:
        """(N, 2) pixel coordinates of (N, 3) world points."""
        pts = np.atleast_2d(np.asarray(points, dtype=np.float64))
        clip = np.c_[pts, np.ones(len(pts))] @ self.view_projection.T
        ndc = clip[:, :2] / clip[:, 3:4]
        return np.c_[(ndc[:, 0] + 1.0) * self.width / 2.0, (1.0 - ndc[:, 1]) * self.height / 2.0]

    def rays(self, px, py) -> tuple[np.ndarray, np.ndarray]:
        """World rays through pixel positions (arrays of equal shape).

        Returns origins on the near clip plane and unit directions, each (..., 3).
        """
        nx, ny = self.pixel_to_ndc(px, py)
        inv = np.linalg.inv(self.view_projection)
        shape = np.shape(nx)
        nx, ny = np.ravel(nx), np.ravel(ny)
        near = np.c_[nx, ny, -np.ones_like(nx), np.ones_like(nx)] @ inv.T
        far = np.c_[nx, ny, np.ones_like(nx), np.ones_like(nx)] @ inv.T
        near = near[:, :3] / near[:, 3:4]
        far = far[:, :3] / far[:, 3:4]
        d = far - near
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return near.reshape(*shape, 3), d.reshape(*shape, 3)

    def view_depth(self, ndc_depth: np.ndarray, background: float) -> np.ndarray:
        """Distance along the view axis (Blender's Z pass) of each pixel of a (height, width)
        depth buffer in [0, 1] (row 0 at the top); ``background`` where nothing was drawn
        (depth 1)."""
        depth = np.asarray(ndc_depth, dtype=np.float64)
        py, px = np.mgrid[0 : self.height, 0 : self.width] + 0.5
        nx, ny = self.pixel_to_ndc(px, py)
        points = np.stack([nx, ny, 2.0 * depth - 1.0, np.ones_like(depth)], axis=-1) @ np.linalg.inv(self.projection).T
        distance = -points[..., 2] / points[..., 3]
        return np.where(depth < 1.0, distance, background)

    def pixel_centre_rays(self) -> tuple[np.ndarray, np.ndarray]:
        """Rays through every pixel centre, each (height, width, 3), row 0 at the top."""
        py, px = np.mgrid[0 : self.height, 0 : self.width] + 0.5
        return self.rays(px, py)


DEFAULT_FOV_X = math.radians(40.0)
# From the data's centre towards the camera that frames it by default: in front, to the right, above.
DEFAULT_VIEW_DIRECTION = (1.0, -1.3, 0.8)


def frame_points(
    points, width: int, height: int, direction=DEFAULT_VIEW_DIRECTION, fov_x=DEFAULT_FOV_X, up=(0.0, 0.0, 1.0)
) -> Camera:
    """A perspective camera looking along ``-direction`` that fits every point in view."""
    pts = np.asarray(points, dtype=np.float64)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    radius = float(np.linalg.norm(pts - centre, axis=1).max()) or 1.0
    fov_y = 2.0 * math.atan(math.tan(fov_x / 2.0) * height / width)
    distance = radius / math.sin(min(fov_x, fov_y) / 2.0)
    d = np.asarray(direction, dtype=np.float64)
    eye = centre + distance * d / np.linalg.norm(d)
    return Camera.perspective(
        look_at(eye, centre, up),
        width,
        height,
        fov_x,
        clip_start=max(1e-4, (distance - radius) * 0.5),
        clip_end=(distance + radius) * 2.0,
    )


# The share of the frame's width and height left around a fitted volume (``fit_points``).
FIT_MARGIN = 0.06


def fit_points(
    points,
    width: int,
    height: int,
    direction=DEFAULT_VIEW_DIRECTION,
    fov_x=DEFAULT_FOV_X,
    up=(0.0, 0.0, 1.0),
    margin: float = FIT_MARGIN,
) -> Camera:
    """A perspective camera looking along ``-direction`` at the points' centre from as close
    as it can while every point (a box's corners) stays in view, ``margin`` of the frame
    left free on each side: the nearest distance d at which |x| <= tan(fov_x/2)(1 - 2 margin)
    (d - z) for every point (x, y, z in the view's axes about the centre), and so for y."""
    pts = np.asarray(points, dtype=np.float64)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    fov_y = 2.0 * math.atan(math.tan(fov_x / 2.0) * height / width)
    axes = look_at(centre + np.asarray(direction, dtype=np.float64), centre, up)[:3, :3]
    local = (pts - centre) @ axes  # columns: right, up, back (towards the camera)
    keep = 1.0 - 2.0 * margin
    tan_x, tan_y = math.tan(fov_x / 2.0) * keep, math.tan(fov_y / 2.0) * keep
    distance = float(np.max(np.maximum(np.abs(local[:, 0]) / tan_x, np.abs(local[:, 1]) / tan_y) + local[:, 2]))
    radius = float(np.linalg.norm(pts - centre, axis=1).max()) or 1.0
    distance = max(distance, 1e-6 * radius)
    d = np.asarray(direction, dtype=np.float64)
    eye = centre + distance * d / np.linalg.norm(d)
    near = distance - float(local[:, 2].max())
    return Camera.perspective(
        look_at(eye, centre, up),
        width,
        height,
        fov_x,
        clip_start=max(1e-4, 0.5 * near),
        clip_end=(distance + radius) * 2.0,
    )


def view_camera(
    points,
    width: int,
    height: int,
    *,
    eye=None,
    target=None,
    up=(0.0, 0.0, 1.0),
    direction=DEFAULT_VIEW_DIRECTION,
    fov_x=DEFAULT_FOV_X,
    ortho_width: float | None = None,
) -> Camera:
    """The camera a user describes for a view of ``points`` (a volume's world corners):
    with none of ``eye``, ``target`` and ``ortho_width`` one that frames them
    (``frame_points``); else looking from ``eye`` (default: 3 radii along ``direction``
    from the target) at ``target`` (default: the points' centre), perspective with
    ``fov_x`` radians or orthographic ``ortho_width`` wide, clipped around the points."""
    if eye is None and target is None and ortho_width is None:
        return frame_points(points, width, height, direction=direction, fov_x=fov_x, up=up)
    pts = np.asarray(points, dtype=np.float64)
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    target = np.asarray(target if target is not None else centre, dtype=np.float64)
    radius = float(np.linalg.norm(pts - centre, axis=1).max())
    if eye is None:
        d = np.asarray(direction, dtype=np.float64)
        eye = target + 3.0 * radius * d / np.linalg.norm(d)
    c2w = look_at(tuple(eye), tuple(target), up)
    distance = float(np.linalg.norm(np.subtract(eye, target)))
    clip = (max(1e-4, (distance - radius) * 0.5), (distance + radius) * 2.0 + 1.0)
    if ortho_width is not None:
        return Camera.orthographic(c2w, width, height, ortho_width, *clip)
    return Camera.perspective(c2w, width, height, fov_x, *clip)


def ortho_near(p) -> float:
    """The near clip distance of an orthographic projection matrix."""
    # p22 = -2/(f-n), p23 = -(f+n)/(f-n)  =>  n = (p23 + 1) / p22
    return float((p[2, 3] + 1.0) / p[2, 2])


def ortho_far(p) -> float:
    """The far clip distance of an orthographic projection matrix."""
    return float((p[2, 3] - 1.0) / p[2, 2])
