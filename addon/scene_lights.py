"""What lights a volume in the viewport: the Blender scene's lights and world as the
preview's ``core.lighting`` values (the lit preview's suns and point lights, the shaded
composite's light direction)."""

from __future__ import annotations

from ..core.lighting import MAX_LIGHTS, Light, Lights, Shading
from .scene_snapshot import POINT_POWER_TO_INTENSITY, point_lights_of, suns_of, world_color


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
