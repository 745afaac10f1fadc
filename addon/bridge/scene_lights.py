"""The Blender scene's lights and world as values: what the renderers' common question
(``scene_snapshot``) and the preview's ``core.lighting`` (the lit preview's suns and point
lights, the shaded composite's light direction) read from a scene."""

from __future__ import annotations

import math

import numpy as np

from ...core.lighting import MAX_LIGHTS, Light, Lights, Shading

# A Blender point light of Power P watts has radiant intensity P / (4 pi) W/sr
# in Cycles: the reference check tells it from the other reading found in the
# wild, P / (4 pi^2), by the factor pi (with that one Cycles comes out pi times
# brighter than Mitsuba; tests/bridge/test_reference_check.py).
POINT_POWER_TO_INTENSITY = 4.0 * math.pi


def world_color(scene) -> tuple:
    """The world background's colour times strength (a constant environment)."""
    world = scene.world
    if world is None or world.node_tree is None or "Background" not in world.node_tree.nodes:
        return (0.0, 0.0, 0.0)
    background = world.node_tree.nodes["Background"]
    strength = background.inputs["Strength"].default_value
    return tuple(float(c) * strength for c in background.inputs["Color"].default_value[:3])


def suns_of(scene) -> list:
    """(direction of travel (3,), irradiance (r, g, b)) of every visible sun."""
    return [
        (_shine_direction(obj), tuple(float(c) * obj.data.energy for c in obj.data.color))
        for obj in _visible_lights(scene, "SUN")
    ]


def point_lights_of(scene, power_to_intensity: float) -> list:
    """(position (3,), intensity (r, g, b) W/sr) of every visible point light."""
    lights = []
    for obj in _visible_lights(scene, "POINT"):
        intensity = tuple(float(c) * obj.data.energy / power_to_intensity for c in obj.data.color)
        lights.append((tuple(obj.matrix_world.translation), intensity))
    return lights


def _visible_lights(scene, kind: str) -> list:
    return [o for o in scene.objects if o.type == "LIGHT" and o.data.type == kind and not o.hide_render]


def _shine_direction(obj) -> tuple:
    """The unit direction a light shines in: its local -Z in the world."""
    from mathutils import Vector

    direction = np.array(obj.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0)))
    return tuple(direction / np.linalg.norm(direction))


def spot_lights_of(scene, power_to_intensity: float) -> list:
    """(position, direction, intensity (r, g, b) W/sr, half cone angle, blend) of every visible spot."""
    spots = []
    for obj in _visible_lights(scene, "SPOT"):
        intensity = tuple(float(c) * obj.data.energy / power_to_intensity for c in obj.data.color)
        spots.append(
            (
                tuple(obj.matrix_world.translation),
                _shine_direction(obj),
                intensity,
                0.5 * float(obj.data.spot_size),
                float(obj.data.spot_blend),
            )
        )
    return spots


# Mitsuba's emitter shapes for Blender's area light shapes, and their area in (size x, size y).
AREA_SHAPES = {
    "SQUARE": ("rectangle", lambda sx, sy: sx * sx),
    "RECTANGLE": ("rectangle", lambda sx, sy: sx * sy),
    "DISK": ("disk", lambda sx, sy: math.pi * sx * sx / 4.0),
    "ELLIPSE": ("disk", lambda sx, sy: math.pi * sx * sy / 4.0),
}


def area_lights_of(scene) -> list:
    """(Mitsuba shape, its to_world (4, 4), radiance (r, g, b) W/(m^2 sr)) of every visible area
    light: Power P over pi and the area (a Lambertian emitter of power P has radiance P / (pi A))."""
    areas = []
    for obj in _visible_lights(scene, "AREA"):
        data = obj.data
        sx = float(data.size)
        sy = sx if data.shape in ("SQUARE", "DISK") else float(data.size_y)
        shape, area = AREA_SHAPES[data.shape]
        # Mitsuba's shapes span [-1, 1] and face +z; Blender's face -z: half the size, and a
        # half turn about x (determinant stays positive, so the front stays the front).
        to_world = np.array(obj.matrix_world) @ np.diag([0.5 * sx, -0.5 * sy, -1.0, 1.0])
        radiance = tuple(float(c) * data.energy / (math.pi * area(sx, sy)) for c in data.color)
        areas.append((shape, to_world, radiance))
    return areas


def scene_light_list(scene) -> list:
    """Every visible sun and point light as a core Light (suns first, in the scene's order)."""
    lights = [Light("sun", direction, rgb) for direction, rgb in suns_of(scene)]
    lights += [Light("point", position, rgb) for position, rgb in point_lights_of(scene, POINT_POWER_TO_INTENSITY)]
    return lights


def lights_of(scene, settings) -> Lights:
    """The lit preview's lights for an object's ``volviz`` settings: the first MAX_LIGHTS
    suns and point lights (spot and area lights are not shadowed here), the world's colour
    times strength, the object's anisotropy and shadow resolution."""
    return Lights(
        tuple(scene_light_list(scene)[:MAX_LIGHTS]),
        world=world_color(scene),
        anisotropy=settings.anisotropy,
        shadow_resolution=settings.shadow_resolution,
    )


def shading_of(scene, settings) -> Shading:
    """The shaded composite's settings: a headlight, or towards the scene's first sun."""
    direction = None
    if settings.shade_light == "sun":
        suns = suns_of(scene)
        if suns:
            direction = tuple(-c for c in suns[0][0])
    return Shading(
        ambient=settings.shade_ambient,
        diffuse=settings.shade_diffuse,
        specular=settings.shade_specular,
        shininess=settings.shade_shininess,
        light_direction=direction,
        gradient=settings.gradient_method,
        gradient_modulation=settings.gradient_modulation,
    )
