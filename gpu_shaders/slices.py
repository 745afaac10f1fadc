"""Slices: orthogonal planes, the multi-slice view and oblique planes in any orientation,
cut to the volume's own box, coloured by its transfer function, optionally
semi-transparent. Every slice is a polygon in texture space whose fragments sample the
volume where they lie."""

from __future__ import annotations

import numpy as np

from ..core.camera import Camera
from ..core.slice_settings import SliceSettings, box_polygon, texture_plane
from ..core.transfer_function import LOG_FLOOR, LUT_SIZE
from .ray_proxy import gpu_matrix
from .raymarch import VolumeResources, offscreen_image
from .shader_library import compiled, source


def slice_shader(log_scale: bool, blend: bool = False):
    """The TF-coloured slice shader for a log-scaled TF or not, one time step or two blended (cached)."""
    return compiled("slices", (log_scale, blend), lambda: _slice_info(log_scale, blend))


def _slice_info(log_scale: bool, blend: bool):
    import gpu

    iface = gpu.types.GPUStageInterfaceInfo("volviz_slice_iface")
    iface.smooth("VEC3", "tex_pos")
    info = gpu.types.GPUShaderCreateInfo()
    info.vertex_in(0, "VEC3", "pos")
    info.vertex_out(iface)
    info.push_constant("MAT4", "model_view_projection")
    info.push_constant("VEC4", "slice_params")  # TF offset, TF scale, opacity, weight of next_tex
    info.sampler(0, "FLOAT_3D", "volume_tex")
    info.sampler(1, "FLOAT_1D", "tf_lut")
    if blend:
        info.sampler(2, "FLOAT_3D", "next_tex")
        info.define("INTERPOLATE_STEPS", "1")
    info.fragment_out(0, "VEC4", "frag_color")
    info.define("LUT_SIZE", str(LUT_SIZE))
    info.define("LOG_FLOOR", repr(LOG_FLOOR))
    if log_scale:
        info.define("LOG_SCALE", "1")
    info.vertex_source(source("slice_vert.glsl"))
    info.fragment_source(source("transfer_function_lib.glsl") + source("slice_frag.glsl"))
    return info


def slice_polygons(settings: SliceSettings, tex_to_world) -> list[np.ndarray]:
    """Every slice as a texture-space polygon (k, 3): the axis planes' quads, then each
    oblique plane cut to the box (those that miss it left out)."""
    polygons = []
    for axis, fraction in settings.planes:
        u, v = [a for a in range(3) if a != axis]
        quad = np.zeros((4, 3))
        for n, (a, b) in enumerate(((0, 0), (1, 0), (1, 1), (0, 1))):
            quad[n, axis], quad[n, u], quad[n, v] = fraction, a, b
        polygons.append(quad)
    for plane in settings.oblique:
        polygon = box_polygon(texture_plane(plane, tex_to_world))
        if len(polygon):
            polygons.append(polygon)
    return polygons


def draw_slices(resources: VolumeResources, object_to_world, view, projection, settings: SliceSettings) -> None:
    """Draw the slices into the bound framebuffer, back to front, premultiplied."""
    import gpu
    from gpu_extras.batch import batch_for_shader

    tex_to_world = np.asarray(object_to_world, np.float64) @ resources.volume.unit_box_to_world()
    polygons = slice_polygons(settings, tex_to_world)
    if not polygons:
        return
    mvp = np.asarray(projection) @ np.asarray(view) @ tex_to_world
    blend = resources.next_tex is not None
    shader = slice_shader(resources.tf.log_scale, blend)
    # Sort slices far to near (view-space depth of their centres) for "over" blending.
    model_view = np.asarray(view) @ tex_to_world
    order = np.argsort([(model_view @ (*p.mean(axis=0), 1.0))[2] for p in polygons])  # most negative: farthest
    vertices, triangles = [], []
    for k in order:
        base = len(vertices)
        vertices += [tuple(float(c) for c in point) for point in polygons[k]]
        triangles += [(base, base + n, base + n + 1) for n in range(1, len(polygons[k]) - 1)]  # a fan
    batch = batch_for_shader(shader, "TRIS", {"pos": vertices}, indices=triangles)
    offset, scale = resources.shader_normalisation
    shader.bind()
    shader.uniform_float("model_view_projection", gpu_matrix(mvp))
    shader.uniform_float("slice_params", (offset, scale, settings.opacity, resources.blend))
    shader.uniform_sampler("volume_tex", resources.volume_tex)
    if blend:
        shader.uniform_sampler("next_tex", resources.next_tex)
    shader.uniform_sampler("tf_lut", resources.lut_tex)
    gpu.state.blend_set("ALPHA_PREMULT")
    batch.draw(shader)
    gpu.state.blend_set("NONE")


def render_slices(
    resources: VolumeResources, camera: Camera, settings: SliceSettings, object_to_world=None
) -> np.ndarray:
    """Offscreen image of the slices alone (see ``raymarch.offscreen_image``)."""
    matrix = np.eye(4) if object_to_world is None else np.asarray(object_to_world)
    return offscreen_image(camera, lambda view, projection: draw_slices(resources, matrix, view, projection, settings))
