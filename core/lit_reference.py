"""CPU references of the preview's lighting (``core.lighting`` has the equations), written
apart from the GLSL: float64, index-space points sampled trilinearly by scipy with edge
clamping, and the shadows marched exactly from every sample (no shadow volume), so the
preview's shadow-volume interpolation is part of what they check.

Each returns a ``lighting`` callable for ``raymarch_reference.integrate_emission_absorption``:
``lighting(colors, index_points, world_dirs) -> lit colours``.
"""

from __future__ import annotations

import numpy as np

from .lighting import GRADIENT_FULL_SPAN, Lights, Shading, henyey_greenstein
from .raymarch_reference import ray_box_interval, sample
from .transfer_function import TransferFunction
from .volume import Volume


def gradients(volume: Volume, points_idx: np.ndarray) -> np.ndarray:
    """World gradients (N, 3) of the trilinear field at index points: central differences
    one voxel apart, taken to world by the affine's inverse transpose."""
    g_idx = np.empty((len(points_idx), 3))
    for axis in range(3):
        step = np.zeros(3)
        step[axis] = 1.0
        g_idx[:, axis] = 0.5 * (sample(volume, points_idx + step) - sample(volume, points_idx - step))
    inverse = np.linalg.inv(volume.index_to_world[:3, :3])
    return g_idx @ inverse  # (A^-T g)^T = g^T A^-1


def shaded(volume: Volume, tf: TransferFunction, shading: Shading):
    """The Blinn-Phong shading of the composite (two-sided, headlight or a direction)."""
    h_min = min(volume.voxel_size)
    scale = tf.normalisation[1]

    def lighting(colors, points_idx, world_dirs):
        g = gradients(volume, points_idx)
        magnitude = np.linalg.norm(g, axis=1)
        eye = -world_dirs / np.linalg.norm(world_dirs, axis=1, keepdims=True)
        n = -g / np.maximum(magnitude, 1e-300)[:, None]
        n *= np.where(np.sum(n * eye, axis=1) < 0, -1.0, 1.0)[:, None]
        light = eye if shading.light_direction is None else np.broadcast_to(shading.light_direction, eye.shape)
        diffuse = np.maximum(np.sum(n * light, axis=1), 0.0)
        half = light + eye
        half /= np.maximum(np.linalg.norm(half, axis=1, keepdims=True), 1e-300)
        specular = np.where(diffuse > 0, np.maximum(np.sum(n * half, axis=1), 0.0) ** shading.shininess, 0.0)
        lit = colors * (shading.ambient + shading.diffuse * diffuse)[:, None] + (shading.specular * specular)[:, None]
        if shading.gradient_modulation:
            w = np.minimum(magnitude * h_min * scale / GRADIENT_FULL_SPAN, 1.0)[:, None]
            lit = colors + w * (lit - colors)
        return np.where((magnitude > 1e-30)[:, None], lit, colors)

    return lighting


def transmittance(volume: Volume, tf: TransferFunction, points_idx, directions_world, reach_world=None, step=None):
    """exp(-optical depth) from index points along world directions (N, 3) to the volume
    box's face or ``reach_world`` (N,) away, the midpoint rule at ``step`` world units (default
    a quarter of the smallest voxel)."""
    if step is None:
        step = min(volume.voxel_size) / 4.0
    world_to_index = np.linalg.inv(volume.index_to_world)[:3, :3]
    d_idx = np.asarray(directions_world, dtype=np.float64) @ world_to_index.T
    world_per_index = 1.0 / np.linalg.norm(d_idx, axis=1)
    d_idx *= world_per_index[:, None]
    n = np.asarray(volume.shape, dtype=np.float64)
    _, t_exit = ray_box_interval(points_idx, d_idx, np.full(3, -0.5), n - 0.5)
    if reach_world is not None:
        t_exit = np.minimum(t_exit, np.asarray(reach_world) / world_per_index)
    t_exit = np.maximum(t_exit, 0.0)
    pieces = max(1, int(np.ceil((t_exit * world_per_index).max(initial=0.0) / step)))
    tau = np.zeros(len(points_idx))
    for m in range(pieces):
        at = points_idx + ((m + 0.5) / pieces * t_exit)[:, None] * d_idx
        tau += tf.classify(sample(volume, at))[1]
    return np.exp(-tau * t_exit * world_per_index / pieces)


def ambient_directions(volume: Volume) -> list:
    """The world's six directions: towards the faces of the volume's box, along its own axes."""
    axes = volume.index_to_world[:3, :3] / np.linalg.norm(volume.index_to_world[:3, :3], axis=0)
    return [sign * axes[:, a] for a in range(3) for sign in (1.0, -1.0)]


def single_scattering(volume: Volume, tf: TransferFunction, lights: Lights, step=None):
    """Single scattering of the lights and the world (the TF colour the albedo), each
    sample's shadows marched to the box's face (or to a point light)."""

    def lighting(colors, points_idx, world_dirs):
        world_points = volume.index_to_world_points(points_idx)
        eye = -world_dirs / np.linalg.norm(world_dirs, axis=1, keepdims=True)
        light_in = np.zeros_like(colors)
        for light in lights.lights:
            if light.kind == "sun":
                travel = np.broadcast_to(light.vector, eye.shape)
                irradiance = np.broadcast_to(light.radiant, colors.shape)
                shadow = transmittance(volume, tf, points_idx, -travel, step=step)
            else:
                offset = world_points - np.asarray(light.vector)
                r = np.linalg.norm(offset, axis=1)
                travel = offset / r[:, None]
                irradiance = light.radiant[None, :] / (r * r)[:, None]
                shadow = transmittance(volume, tf, points_idx, -travel, reach_world=r, step=step)
            phase = henyey_greenstein(np.sum(travel * eye, axis=1), lights.anisotropy)
            light_in += irradiance * (shadow * phase)[:, None]
        if lights.ambient:
            weighted = weights = 0.0
            for a in ambient_directions(volume):  # light from a travels along -a
                w = henyey_greenstein(-eye @ np.asarray(a, dtype=np.float64), lights.anisotropy)
                weighted = weighted + w * transmittance(
                    volume, tf, points_idx, np.broadcast_to(a, eye.shape), step=step
                )
                weights = weights + w
            light_in += np.asarray(lights.world)[None, :] * (weighted / weights)[:, None]
        return colors * light_in

    return lighting


def slab_single_scattering(albedo, sigma: float, depth: float, irradiance, cos_sun: float, phase: float) -> np.ndarray:
    """Closed form: a sun of ``irradiance`` entering a homogeneous slab of ``depth`` through
    the face the eye looks into, at ``cos_sun`` to its normal, seen along the normal:
    ``a E p (1 - exp(-sigma L (1 + 1/mu))) / (1 + 1/mu)`` (phase p at the angle between them)."""
    k = 1.0 + 1.0 / cos_sun
    return np.asarray(albedo, dtype=np.float64) * np.asarray(irradiance) * phase * -np.expm1(-sigma * depth * k) / k
