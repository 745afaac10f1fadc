"""A VolViz scene (core values) as a Mitsuba 3 scene dictionary.

Conventions written down once:
* Camera: Mitsuba cameras look along local +Z with +Y up and +X to the
  left; Blender's look along -Z with +X to the right, so
  ``to_world = camera_to_world @ diag(-1, 1, -1, 1)``. Field of view is
  horizontal (``fov_axis = 'x'``). An orthographic sensor maps [-1, 1] of
  its local x and [-1/aspect, 1/aspect] of y to the film, so its to_world
  also scales x and y by half the view's width. Lens shift: a perspective
  camera's off-axis projection terms become Mitsuba's principal point offset
  (p02 / 2, -p12 / 2, fractions of the film); an orthographic camera's shift
  moves the sensor in its own plane. Mitsuba's pixels are square: a view with
  non-square ones (Blender's pixel aspect) is rendered on a film ``film_factors``
  times finer along each axis, whose pixels are square, and boxed back to the camera's
  pixels (``render_mitsuba``); the sensor's film fractions are the same on both.
* Volume: ``gridvolume`` spans the unit cube with texel centres at
  (i + 1/2) / n, the same as the GPU preview, so its to_world is
  ``Volume.unit_box_to_world()``; the bounding ``cube`` shape spans [-1, 1]^3.
* The medium's extinction and albedo grids are the TF applied per voxel
  (pre-classification). Cycles classifies after interpolation; the two agree
  where the TF is linear over each voxel's value span (true for the ramp
  presets inside the value range).
* Environment: a constant emitter of the world colour times strength,
  Cycles' world background; or an equirectangular Environment Texture as
  Mitsuba's ``envmap`` (pixels times strength, linear; ENVMAP_TO_WORLD).
* Sun: Blender's sun Strength is irradiance in W/m^2, as Mitsuba's
  ``directional`` takes it; the light travels along the sun's local -Z; its
  angle is set to 0 (a point on the sky) for comparison.
* Point and spot lights: Blender's Power P is radiant intensity P / (4 pi) W/sr
  (a spot: inside its cone, hard edge at Blend 0). Area lights: Lambertian, one
  side, radiance P / (pi A) (see SpotLight, AreaLight).
* Phase: the Principled Volume's Anisotropy is the Henyey-Greenstein g of
  Mitsuba's ``hg`` phase (same sign convention: g > 0 scatters forward).
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..core.camera import Camera
from ..core.effects import Effects
from ..core.errors import VolVizError
from ..core.transfer_function import TransferFunction
from ..core.volume import Volume

BLENDER_TO_MITSUBA_CAMERA = np.diag([-1.0, 1.0, -1.0, 1.0])
# Mitsuba's envmap is Y-up with u = atan2(x, -z) / 2 pi; Blender's equirectangular world
# texture is Z-up with u = 1/2 - atan2(y, x) / 2 pi and v = acos(z) / pi from the top row.
# The rotation taking Mitsuba's local axes (x, y, z) to Blender's world (y, z, x): found by
# rendering a u/v gradient sky in both along seven directions (tests/bridge/test_reference_check.py
# checks it within noise, and a quarter-turned map is reported as different).
ENVMAP_TO_WORLD = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])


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
    4 pi (addon.bridge.scene_lights.POINT_POWER_TO_INTENSITY, checked against Cycles)."""

    position: tuple[float, float, float]
    intensity: tuple[float, float, float]


@dataclass(frozen=True)
class SpotLight:
    """A spot light. position, direction (the cone's axis, world); intensity (r, g, b) W/sr
    on the axis; cutoff : half the cone's full angle, radians. Blender's spot of Power P has
    the intensity of a point light of that power, P / (4 pi), inside its cone, and a hard
    edge at Blend 0 (Mitsuba's ``spot`` with beam width = cutoff); other blends differ in
    shape from Mitsuba's linear falloff and are refused by the check."""

    position: tuple[float, float, float]
    direction: tuple[float, float, float]
    intensity: tuple[float, float, float]
    cutoff: float


@dataclass(frozen=True)
class AreaLight:
    """A one-sided area light. to_world : (4, 4) maps Mitsuba's shape (``rectangle``:
    [-1, 1]^2, ``disk``: the unit disk, both at z = 0 emitting towards +z) onto the light;
    radiance : (r, g, b) W/(m^2 sr), uniform (Lambertian). From Blender: Power P over the
    area A and pi, P / (pi A) times the colour (addon.bridge.scene_lights.area_lights_of)."""

    shape: str
    to_world: np.ndarray
    radiance: tuple[float, float, float]


@dataclass(frozen=True)
class Medium:
    """One more volume of a scene: its placed grid, TF and Henyey-Greenstein g."""

    volume: Volume
    tf: TransferFunction
    anisotropy: float = 0.0


@dataclass(frozen=True)
class ReferenceScene:
    """What both renderers are asked: the volumes (the first in ``volume``, ``tf``,
    ``anisotropy``, any others in ``more_media``; their boxes must not overlap, as Mitsuba
    does not nest media), a camera, the world (a constant colour or an environment map)
    and the lights."""

    volume: Volume
    tf: TransferFunction
    camera: Camera
    environment: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sun: Sun | None = None
    anisotropy: float = 0.0
    multiple_scattering: bool = False
    points: tuple = ()
    spots: tuple = ()
    areas: tuple = ()
    environment_map: np.ndarray | None = None  # (H, W, 3) linear radiance, row 0 at the top; replaces environment
    more_media: tuple = ()

    @property
    def media(self) -> tuple[Medium, ...]:
        return (Medium(self.volume, self.tf, self.anisotropy), *self.more_media)

    @property
    def effects(self) -> Effects:
        albedo = float(max(np.max([c for _, c in m.tf.color_points]) for m in self.media))
        lit = (
            max(self.environment) > 0
            or (self.environment_map is not None and float(np.max(self.environment_map)) > 0)
            or (self.sun is not None and max(self.sun.irradiance) > 0)
            or any(max(p.intensity) > 0 for p in self.points)
            or any(max(p.intensity) > 0 for p in self.spots)
            or any(max(a.radiance) > 0 for a in self.areas)
        )
        return Effects.for_medium(albedo=albedo, emission=False, environment=lit, multiple=self.multiple_scattering)


# The largest film factor for non-square pixels, and how close their ratio must be.
MAX_FILM_FACTOR = 16
FILM_FACTOR_TOLERANCE = 1e-6


def film_factors(camera: Camera) -> tuple[int, int]:
    """(fx, fy): the film Mitsuba renders the camera's view on is (width fx, height fy)
    pixels, square ones: fx / fy is the camera's pixel aspect (a pixel's width over its
    height, from its projection), as a ratio of small integers; (1, 1) for square pixels.
    A pixel aspect no such ratio matches is refused."""
    p = camera.projection
    aspect = float(p[1, 1] / p[0, 0]) * camera.height / camera.width
    if abs(aspect - 1.0) <= FILM_FACTOR_TOLERANCE:
        return 1, 1
    ratio = Fraction(aspect).limit_denominator(MAX_FILM_FACTOR)
    if ratio.numerator > MAX_FILM_FACTOR or abs(float(ratio) / aspect - 1.0) > FILM_FACTOR_TOLERANCE:
        raise VolVizError(
            f"a pixel aspect of {aspect:.6g} is no ratio of integers up to {MAX_FILM_FACTOR}: Mitsuba's pixels are "
            "square, and the check renders such views on a finer film of square ones",
            element="camera",
        )
    return ratio.numerator, ratio.denominator


def sensor_dict(camera: Camera, spp: int, seed: int) -> dict:
    import mitsuba as mi

    p = camera.projection
    camera_to_world = camera.camera_to_world
    if camera.is_orthographic and (p[0, 3] or p[1, 3]):
        # Lens shift of an orthographic view moves the view in its own plane.
        shift = np.eye(4)
        shift[:2, 3] = (-p[0, 3] / p[0, 0], -p[1, 3] / p[1, 1])
        camera_to_world = camera_to_world @ shift
    to_world = camera_to_world @ BLENDER_TO_MITSUBA_CAMERA
    fx, fy = film_factors(camera)
    film = {
        "type": "hdrfilm",
        "width": camera.width * fx,
        "height": camera.height * fy,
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
        # Lens shift: the off-axis terms of the projection, as fractions of the film
        # (Mitsuba's: +x right, +y down; the projection's y points up).
        "principal_point_offset_x": float(p[0, 2] / 2.0),
        "principal_point_offset_y": float(-p[1, 2] / 2.0),
        "film": film,
        "sampler": sampler,
    }


def medium_grids(volume: Volume, tf: TransferFunction):
    """(sigma_t (nz, ny, nx, 1), albedo (nz, ny, nx, 3)) float32, Mitsuba's z-major layout."""
    color, sigma = tf.classify(volume.data)
    sigma_zyx = np.ascontiguousarray(sigma.transpose(2, 1, 0)[..., None], dtype=np.float32)
    albedo_zyx = np.ascontiguousarray(np.clip(color, 0.0, 1.0).transpose(2, 1, 0, 3), dtype=np.float32)
    return sigma_zyx, albedo_zyx


def scene_dict(scene: ReferenceScene, spp: int = 64, seed: int = 0, max_depth: int | None = None) -> dict:
    """max_depth : override the depth the scene's effects ask for (to price a skipped effect)."""

    return {
        "type": "scene",
        "integrator": {
            "type": "volpath",
            "max_depth": scene.effects.mitsuba_max_depth if max_depth is None else int(max_depth),
        },
        "sensor": sensor_dict(scene.camera, spp, seed),
        **_lights(scene),
        **{f"volume_box_{k}" if k else "volume_box": _medium_box(m) for k, m in enumerate(scene.media)},
    }


def _medium_box(medium: Medium) -> dict:
    """A null-surfaced cube around one volume, holding its heterogeneous medium."""
    import mitsuba as mi

    sigma, albedo = medium_grids(medium.volume, medium.tf)
    grid_to_world = mi.ScalarTransform4f(medium.volume.unit_box_to_world().tolist())
    half = np.diag([0.5, 0.5, 0.5, 1.0])
    half[:3, 3] = 0.5
    return {
        "type": "cube",
        "to_world": mi.ScalarTransform4f((medium.volume.unit_box_to_world() @ half).tolist()),
        "bsdf": {"type": "null"},
        "interior": {
            "type": "heterogeneous",
            "sigma_t": {"type": "gridvolume", "grid": mi.VolumeGrid(sigma), "to_world": grid_to_world},
            "albedo": {"type": "gridvolume", "grid": mi.VolumeGrid(albedo), "to_world": grid_to_world},
            "scale": 1.0,
            "phase": {"type": "hg", "g": float(medium.anisotropy)} if medium.anisotropy else {"type": "isotropic"},
        },
    }


def overlapping_media(volumes) -> tuple[int, int] | None:
    """The first pair of volumes whose world-space boxes (axis-aligned hulls) overlap, or None."""
    boxes = []
    for v in volumes:
        corners = np.asarray(v.world_corners())
        boxes.append((corners.min(axis=0), corners.max(axis=0)))
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            (lo_a, hi_a), (lo_b, hi_b) = boxes[i], boxes[j]
            if np.all(lo_a < hi_b) and np.all(lo_b < hi_a):
                return i, j
    return None


def mitsuba_latitudes(image: np.ndarray) -> np.ndarray:
    """Blender's equirectangular rows for Mitsuba's ``envmap``.

    Both put column i at u = (i + 1/2) / W, but Cycles puts row j at v = (j + 1/2) / H while
    Mitsuba spreads its rows from pole to pole, row j at v = j / (rows - 1). Sampling Cycles'
    bilinear image at 2H + 1 such rows puts a Mitsuba row on every Cycles row (v = (2j + 1) / 2H),
    so Mitsuba's bilinear interpolation between them is Cycles' exactly (clamped at the poles)."""
    h = image.shape[0]
    x = np.clip(np.arange(2 * h + 1) / (2 * h) * h - 0.5, 0.0, h - 1.0)
    i0 = np.minimum(np.floor(x).astype(int), h - 1)
    i1 = np.minimum(i0 + 1, h - 1)
    w = (x - i0)[:, None, None]
    return np.ascontiguousarray(image[i0] * (1.0 - w) + image[i1] * w, dtype=np.float32)


def _lights(scene: ReferenceScene) -> dict:
    lights = {}
    import mitsuba as mi

    if scene.environment_map is not None:
        lights["environment"] = {
            "type": "envmap",
            "bitmap": mi.Bitmap(mitsuba_latitudes(scene.environment_map)),
            "to_world": mi.ScalarTransform4f(ENVMAP_TO_WORLD.tolist()),
        }
    elif max(scene.environment) > 0:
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

    for k, spot in enumerate(scene.spots):
        position = np.asarray(spot.position, dtype=np.float64)
        direction = np.asarray(spot.direction, dtype=np.float64)
        up = (0.0, 0.0, 1.0) if abs(direction[2]) < 0.9 * np.linalg.norm(direction) else (0.0, 1.0, 0.0)
        cutoff = float(np.degrees(spot.cutoff))
        lights[f"spot_{k}"] = {
            "type": "spot",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=position.tolist(), target=(position + direction).tolist(), up=list(up)
            ),
            "intensity": {"type": "rgb", "value": [float(c) for c in spot.intensity]},
            "cutoff_angle": cutoff,
            "beam_width": cutoff * (1.0 - 1e-6),  # a hard edge, as Blender's Blend 0
        }
    for k, area in enumerate(scene.areas):
        lights[f"area_{k}"] = {
            "type": area.shape,
            "to_world": mi.ScalarTransform4f(np.asarray(area.to_world, dtype=np.float64).tolist()),
            "bsdf": {"type": "null"},  # a Blender light neither blocks nor reflects light
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [float(c) for c in area.radiance]}},
        }
    return lights
