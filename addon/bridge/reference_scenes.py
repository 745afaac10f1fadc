"""The reference scenes: small VolViz scenes on which Cycles and Mitsuba must agree
within noise (used by the tests and by benchmarks/reference_benchmark.py)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import bpy
import numpy as np

from ...core import defaults
from ...core.analytic_fields import gaussian_blobs
from ...core.camera import Camera, look_at
from ...core.transfer_function import ramp
from . import scene_setup
from .import_grid import import_grid
from .object_material import refresh_material
from .tf_settings import apply_transfer_function


@dataclass(frozen=True)
class SceneSpec:
    """A rotated 24^3 Gaussian-blob volume, a constant-albedo TF with extinction rising
    linearly over the full data range (so Cycles' post- and Mitsuba's pre-classification
    agree), seen by a 40x32 camera."""

    world: tuple = (1.0, 1.0, 1.0)
    sun: tuple | None = None  # (direction of travel, irradiance rgb)
    point_light: tuple | None = None  # (position, power W)
    spot: tuple | None = None  # (position, direction, power W, full cone angle in degrees)
    area: tuple | None = None  # (position, direction, power W, (size x, size y), shape)
    style: str = "scattering"  # or 'emission' (checked against volviz_ea)
    sky: bool = False  # an equirectangular environment map (gradient_sky) instead of the world colour
    anisotropy: float = 0.0
    max_extinction: float = 6.0
    albedo: float = 1.0  # the TF's colour, the same at every value
    multiple: bool = False
    resolution: tuple = field(default=(40, 32))
    value_scale: float = 1.0  # the field's values times this (and the TF range with them)
    voxel_scale: tuple = (1.0, 1.0, 1.0)  # per-axis factors on the voxel size (anisotropic voxels)


SCENES = {
    "environment": SceneSpec(),
    "absorbing": SceneSpec(albedo=0.0, max_extinction=6.0),
    "anisotropic_voxels": SceneSpec(voxel_scale=(1.3, 0.8, 0.55), albedo=0.8, max_extinction=8.0),
    "emission_absorption": SceneSpec(world=(0.1, 0.15, 0.2), style="emission", max_extinction=6.0),
    "sun_forward_g0.8": SceneSpec(
        world=(0.0, 0.0, 0.0), sun=((0.45, -0.65, -0.3), (3.0, 3.0, 3.0)), anisotropy=0.8, max_extinction=10.0
    ),
    "multiple_scattering": SceneSpec(albedo=0.8, multiple=True, max_extinction=12.0),
    # The lit preview's check against Cycles: a sun, a constant world, g = 0.5.
    "lit_preview": SceneSpec(
        world=(0.15, 0.15, 0.2),
        sun=((0.45, -0.65, -0.3), (3.0, 3.0, 3.0)),
        anisotropy=0.5,
        albedo=0.9,
        max_extinction=8.0,
        resolution=(64, 48),
    ),
    "dense_tau_above_50": SceneSpec(albedo=0.6, max_extinction=400.0),
    "point_light_40W": SceneSpec(
        world=(0.0, 0.0, 0.0), point_light=((1.2, -1.5, 1.0), 40.0), albedo=0.9, max_extinction=10.0
    ),
    # Lights out of the camera's view, from the upper left. The cone (30 degrees) is narrower
    # than the volume seen from the light: its edge cuts the blobs, so a full/half angle
    # mix-up shows as well as a power unit.
    "spot_light_30deg": SceneSpec(
        world=(0.0, 0.0, 0.0),
        spot=((-1.5, -1.0, 2.2), (1.5, 1.0, -2.2), 60.0, 30.0),
        albedo=0.9,
        max_extinction=10.0,
    ),
    "area_light_rectangle": SceneSpec(
        world=(0.0, 0.0, 0.0),
        area=((-1.5, -1.0, 2.2), (1.5, 1.0, -2.2), 60.0, (1.0, 0.5), "RECTANGLE"),
        albedo=0.9,
        max_extinction=10.0,
    ),
    "environment_map": SceneSpec(sky=True, albedo=0.9, max_extinction=8.0),
    "area_light_disk": SceneSpec(
        world=(0.0, 0.0, 0.0),
        area=((-1.5, -1.0, 2.2), (1.5, 1.0, -2.2), 60.0, (0.8, 0.8), "DISK"),
        albedo=0.9,
        max_extinction=10.0,
    ),
}


def gradient_sky(width: int = 64, height: int = 32) -> np.ndarray:
    """(height, width, 3) linear sky, row 0 at the zenith: bright and bluish above, warm
    towards one azimuth, dark below; smooth (low noise) and asymmetric in every direction, so
    a rotated or mirrored mapping changes the light on the volume and the background."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    uu, vv = np.meshgrid(u, v)
    up = np.clip(1.2 - 1.6 * vv, 0.05, None)
    warm = 0.5 + 0.5 * np.cos(2 * np.pi * (uu - 0.2))
    return np.stack([0.3 * up + 0.9 * warm * up, 0.35 * up + 0.3 * warm * up, 0.8 * up], axis=-1).astype(np.float32)


def build_scene(spec: SceneSpec, out_dir) -> Path:
    """Make the scene from factory startup and save it as ``out_dir/scene.blend``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    scene = scene_setup.reset_to_empty_scene()
    blobs = gaussian_blobs((24, 24, 24), size=2.0)
    blobs.data[...] *= spec.value_scale
    np.save(out / "blobs.npy", blobs.data)
    voxel = blobs.voxel_size[0] * np.asarray(spec.voxel_scale, dtype=np.float64)
    result = import_grid(
        out / "blobs.npy",
        out / "blobs.vdb",
        voxel_size=tuple(float(v) for v in voxel),
        origin=tuple(float(o) for o in -0.5 * voxel * (np.asarray(blobs.data.shape) - 1)),
        preset=defaults.PRESET,
        collection=scene.collection,
    )
    obj = bpy.data.objects[result.object_name]
    settings = obj.volviz
    value_range = (float(blobs.data.min()), float(blobs.data.max()))
    apply_transfer_function(settings, ramp(value_range, spec.max_extinction, (spec.albedo,) * 3))
    settings.anisotropy = spec.anisotropy
    settings.multiple_scattering = spec.multiple
    settings.style = spec.style
    refresh_material(obj)
    obj.rotation_euler = (0.3, 0.0, 0.5)  # a rotated object
    width, height = spec.resolution
    scene_setup.add_camera(
        scene, Camera.perspective(look_at((2.6, -3.4, 2.0), (0, 0, 0)), width, height, math.radians(35))
    )
    scene_setup.set_world_color(scene, spec.world, 1.0)
    if spec.sky:
        scene_setup.set_world_environment(scene, gradient_sky(), out / "sky.exr")
    if spec.sun is not None:
        scene_setup.add_sun(scene, *spec.sun)
    if spec.point_light is not None:
        scene_setup.add_point_light(scene, *spec.point_light)
    if spec.spot is not None:
        position, direction, power, degrees = spec.spot
        scene_setup.add_spot_light(scene, position, direction, power, math.radians(degrees))
    if spec.area is not None:
        scene_setup.add_area_light(scene, *spec.area)
    path = (out / "scene.blend").resolve()
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path
