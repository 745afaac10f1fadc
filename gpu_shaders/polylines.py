"""Polylines drawn with depth (streamlines in the VolViz engine's frames): Blender's built-in
smooth-colour polyline shader, each line's points joined segment by segment, as wide on the
screen as a tube of the given world radius is at the lines' median distance."""

from __future__ import annotations

import numpy as np


def pixel_width(points: np.ndarray, radius: float, view, projection, viewport_height: int) -> float:
    """The screen width in pixels of a tube of ``radius`` at the median clip depth of
    ``points`` (a perspective camera; an orthographic one: the same at every depth)."""
    clip = np.c_[points, np.ones(len(points))] @ (np.asarray(projection) @ np.asarray(view)).T
    w = float(np.median(np.abs(clip[:, 3]))) or 1.0
    return max(1.0, 2.0 * radius * abs(float(np.asarray(projection)[1, 1])) * 0.5 * viewport_height / w)


def draw_polylines(lines, view, projection) -> None:
    """Draw ``lines`` ((points (M, 3) world, colours (M, 4) linear RGBA, radius world)) into
    the bound framebuffer, depth tested and written, opaque."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    shader = gpu.shader.from_builtin("POLYLINE_SMOOTH_COLOR")
    x, y, width, height = gpu.state.viewport_get()
    gpu.state.depth_test_set("LESS_EQUAL")
    gpu.state.depth_mask_set(True)
    with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
        gpu.matrix.load_matrix(_matrix(np.asarray(view)))
        gpu.matrix.load_projection_matrix(_matrix(np.asarray(projection)))
        for points, colours, radius in lines:
            if len(points) < 2:
                continue
            segments = np.repeat(np.arange(len(points)), 2)[1:-1]
            batch = batch_for_shader(
                shader,
                "LINES",
                {"pos": points[segments].astype(np.float32), "color": colours[segments].astype(np.float32)},
            )
            shader.bind()
            shader.uniform_float("viewportSize", (float(width), float(height)))
            shader.uniform_float("lineWidth", pixel_width(points, radius, view, projection, height))
            batch.draw(shader)
    gpu.state.depth_test_set("NONE")
    gpu.state.depth_mask_set(False)


def _matrix(m: np.ndarray):
    from mathutils import Matrix

    return Matrix([list(map(float, row)) for row in m])
