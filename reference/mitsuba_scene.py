"""A VolViz scene (core values) as a Mitsuba 3 scene dictionary.

Conventions written down once:
* Camera: Mitsuba cameras look along local +Z with +Y up and +X to the
  left; Blender's look along -Z with +X to the right, so
  ``to_world = camera_to_world @ diag(-1, 1, -1, 1)``. Field of view is
  horizontal (``fov_axis = 'x'``). An orthographic sensor maps [-1, 1] of
  its local x and [-1/aspect, 1/aspect] of y to the film, so its to_world
  also scales x and y by half the view's width.
* Volume: ``gridvolume`` spans the unit cube with texel centres at
  (i + 1/2) / n, the same as the GPU preview, so its to_world is
  ``Volume.unit_box_to_world()``; the bounding ``cube`` shape spans [-1, 1]^3.
* The medium's extinction and albedo grids are the TF applied per voxel
  (pre-classification). Cycles classifies after interpolation; the two agree
  where the TF is linear over each voxel's value span (true for the ramp
  presets inside the value range).
* Environment: a constant emitter of the world colour times strength,
  Cycles' world background. Sun: Blender's sun Strength is irradiance in
  W/m^2, as Mitsuba's ``directional`` takes it; the light travels along the
  sun's local -Z; its angle is set to 0 (a point on the sky) for comparison.
* Phase: the Principled Volume's Anisotropy is the Henyey-Greenstein g of
  Mitsuba's ``hg`` phase (same sign convention: g > 0 scatters forward).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..addon.camera import Camera
from ..addon.effects import Effects
from ..addon.transfer_function import TransferFunction
from ..addon.volume import Volume

BLENDER_TO_MITSUBA_CAMERA = np.diag([-1.0, 1.0, -1.0, 1.0])


@dataclass(frozen=True)
class Sun:
    """A distant light. direction : (3,) the way its light travels (world);
    irradiance : (r, g, b) W/m^2 on a surface facing it (Blender's sun Strength
    times its colour; Mitsuba's ``directional`` irradiance: the same unit)."""

    direction: tuple[float, float, float]
    irradiance: tuple[float, float, float]


@dataclass(frozen=True)
class PointLight:
    """A point light. position : (3,) world; intensity : (r, g, b) radiant intensity
    in W/sr (Mitsuba's ``point``). From Blender: Power P (W) times colour over
    4 pi (operators.reference_check.POINT_POWER_TO_INTENSITY, measured against Cycles)."""

    position: tuple[float, float, float]
    intensity: tuple[float, float, float]


@dataclass(frozen=True)
class ReferenceScene:
    """What both renderers are asked: one volume, its TF and phase, a camera,
    a constant environment and optionally a sun."""

    volume: Volume
    tf: TransferFunction
    camera: Camera
    environment: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sun: Sun | None = None
    anisotropy: float = 0.0
    multiple_scattering: bool = False
    points: tuple = ()

    @property
    def effects(self) -> Effects:
        albedo = float(np.max([c for _, c in self.tf.color_points]))
        lit = (
            max(self.environment) > 0
            or (self.sun is not None and max(self.sun.irradiance) > 0)
            or any(max(p.intensity) > 0 for p in self.points)
        )
        return Effects.for_medium(albedo=albedo, emission=False, environment=lit, multiple=self.multiple_scattering)


def sensor_dict(camera: Camera, spp: int, seed: int) -> dict:
    import mitsuba as mi

    to_world = camera.camera_to_world @ BLENDER_TO_MITSUBA_CAMERA
    p = camera.projection
    film = {
        "type": "hdrfilm",
        "width": camera.width,
        "height": camera.height,
        "rfilter": {"type": "box"},
        "pixel_format": "rgb",
    }
    sampler = {"type": "independent", "sample_count": int(spp), "seed": int(seed)}
    if camera.is_orthographic:
        # Mitsuba's orthographic sensor sees x in [-1, 1] and y in [-1/aspect, 1/aspect]
        # of its local frame: one uniform scale by half the view's width fits both.
        half_w = 1.0 / p[0, 0]
        near = (p[2, 3] + 1.0) / p[2, 2]
        far = (p[2, 3] - 1.0) / p[2, 2]
        return {
            "type": "orthographic",
            "near_clip": float(near),
            "far_clip": float(far),
            "to_world": mi.ScalarTransform4f((to_world @ np.diag([half_w, half_w, 1.0, 1.0])).tolist()),
            "film": film,
            "sampler": sampler,
        }
    near = p[2, 3] / (p[2, 2] - 1.0)
    far = p[2, 3] / (p[2, 2] + 1.0)
    return {
        "type": "perspective",
        "fov": float(np.degrees(camera.fov_x)),
        "fov_axis": "x",
        "near_clip": float(near),
        "far_clip": float(far),
        "to_world": mi.ScalarTransform4f(to_world.tolist()),
        "film": film,
        "sampler": sampler,
    }


def medium_grids(volume: Volume, tf: TransferFunction):
    """(sigma_t (nz, ny, nx, 1), albedo (nz, ny, nx, 3)) float32, Mitsuba's z-major layout."""
    color, sigma = tf.classify(volume.data)
    sigma_zyx = np.ascontiguousarray(sigma.transpose(2, 1, 0)[..., None], dtype=np.float32)
    albedo_zyx = np.ascontiguousarray(np.clip(color, 0.0, 1.0).transpose(2, 1, 0, 3), dtype=np.float32)
    return sigma_zyx, albedo_zyx


def scene_dict(scene: ReferenceScene, spp: int = 64, seed: int = 0) -> dict:
    import mitsuba as mi

    sigma, albedo = medium_grids(scene.volume, scene.tf)
    grid_to_world = mi.ScalarTransform4f(scene.volume.unit_box_to_world().tolist())
    half = np.diag([0.5, 0.5, 0.5, 1.0])
    half[:3, 3] = 0.5
    cube_to_world = mi.ScalarTransform4f((scene.volume.unit_box_to_world() @ half).tolist())
    return {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": scene.effects.mitsuba_max_depth},
        "sensor": sensor_dict(scene.camera, spp, seed),
        **_lights(scene),
        "volume_box": {
            "type": "cube",
            "to_world": cube_to_world,
            "bsdf": {"type": "null"},
            "interior": {
                "type": "heterogeneous",
                "sigma_t": {"type": "gridvolume", "grid": mi.VolumeGrid(sigma), "to_world": grid_to_world},
                "albedo": {"type": "gridvolume", "grid": mi.VolumeGrid(albedo), "to_world": grid_to_world},
                "scale": 1.0,
                "phase": {"type": "hg", "g": float(scene.anisotropy)} if scene.anisotropy else {"type": "isotropic"},
            },
        },
    }


def _lights(scene: ReferenceScene) -> dict:
    lights = {}
    if max(scene.environment) > 0:
        lights["environment"] = {"type": "constant", "radiance": {"type": "rgb", "value": list(scene.environment)}}
    if scene.sun is not None:
        lights["sun"] = {
            "type": "directional",
            "direction": [float(c) for c in scene.sun.direction],
            "irradiance": {"type": "rgb", "value": [float(c) for c in scene.sun.irradiance]},
        }
    for k, point in enumerate(scene.points):
        lights[f"point_{k}"] = {
            "type": "point",
            "position": [float(c) for c in point.position],
            "intensity": {"type": "rgb", "value": [float(c) for c in point.intensity]},
        }
    return lights
