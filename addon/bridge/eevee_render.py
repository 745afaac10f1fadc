"""Final frames with EEVEE, set up to show what the preview and Cycles show.

EEVEE renders volumes in froxels: a grid of view-aligned cells, ``volumetric_tile_size``
pixels wide, between ``volumetric_start`` and ``volumetric_end`` along the view. Its defaults
(8-pixel tiles over 0.1 .. 100 m, 64 slices) blur a volume's edges over 8 pixels and spend
most slices in front of or behind it; here the froxels are as narrow as FROXEL_BUDGET allows
(one pixel up to about 512 x 512) and span the VolViz volumes' depth range, the view transform
is Standard and frames are linear 32-bit EXR, as for Cycles (``cycles_render``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .frame_output import pin_linear_output, render_still, use_engine
from .scene_setup import volume_corners

ENGINE_ID = "BLENDER_EEVEE"


# The most froxels (pixels / tile^2 x slices) a frame's volumes are given: 1-pixel froxels up
# to about 512 x 512 at 128 slices, 2-pixel ones up to 1024^2, 4 at 1920 x 1080 (EEVEE keeps
# several float textures of that many froxels).
FROXEL_BUDGET = 1 << 25
TILE_SIZES = ("1", "2", "4", "8", "16")


@dataclass(frozen=True)
class EeveeSettings:
    samples: int = 16  # anti-aliasing samples per pixel (each also jitters the froxels)
    volume_slices: int = 128  # froxel slices along the view through the volumes' depth
    # froxel width in pixels: '1', '2', '4', '8' or '16'; None: the smallest within FROXEL_BUDGET
    tile_pixels: str | None = None


def tile_for(scene, slices: int) -> str:
    """The smallest froxel width (pixels) whose froxels at the scene's render size and
    ``slices`` fit FROXEL_BUDGET."""
    render = scene.render
    pixels = render.resolution_x * render.resolution_y * (render.resolution_percentage / 100.0) ** 2
    for tile in TILE_SIZES:
        if pixels / int(tile) ** 2 * slices <= FROXEL_BUDGET:
            return tile
    return TILE_SIZES[-1]


def volume_depth_range(scene) -> tuple[float, float] | None:
    """(nearest, farthest) view-axis distance of the VolViz volumes' box corners from the
    scene camera, or None without volumes or camera."""
    corners = volume_corners(scene)
    if corners is None or scene.camera is None:
        return None
    to_camera = np.linalg.inv(np.array(scene.camera.matrix_world))
    depth = -(np.c_[corners, np.ones(len(corners))] @ to_camera.T)[:, 2]
    return float(depth.min()), float(depth.max())


def configure_eevee(scene, settings: EeveeSettings = EeveeSettings()) -> None:
    """EEVEE as the scene's engine, its samples, its froxels fitted to the volumes
    (``fit_volumetrics``), linear output."""
    use_engine(scene, ENGINE_ID)
    scene.eevee.taa_render_samples = settings.samples
    scene.volviz_fit_eevee = settings.tile_pixels is None  # refitted per render (frame_handler.on_render_pre)
    fit_volumetrics(scene, settings)
    scene.render.film_transparent = False
    pin_linear_output(scene)


def fit_volumetrics(scene, settings: EeveeSettings = EeveeSettings()) -> None:
    """EEVEE's froxels for the VolViz volumes: as narrow as FROXEL_BUDGET allows, evenly
    spaced slices through the volumes' depth range (what an import leaves an EEVEE scene
    with; the user's samples and output are left alone)."""
    eevee = scene.eevee
    eevee.volumetric_tile_size = settings.tile_pixels or tile_for(scene, settings.volume_slices)
    eevee.volumetric_samples = settings.volume_slices
    eevee.volumetric_sample_distribution = 0.0  # slices evenly spaced through the range
    depth = volume_depth_range(scene)
    eevee.use_volume_custom_range = depth is not None
    if depth is not None:
        near, far = depth
        margin = 0.01 * (far - near)
        eevee.volumetric_start = max(scene.camera.data.clip_start, near - margin)
        eevee.volumetric_end = max(eevee.volumetric_start + 1e-3, far + margin)


def render_eevee(scene) -> np.ndarray:
    """Render the scene camera's view with EEVEE: (height, width, 4) float32 linear RGBA,
    row 0 at the top."""
    return render_still(scene)
