"""Blender scene pieces built from core values: cameras and the world."""

from __future__ import annotations

import math

import numpy as np

from ..addon.camera import Camera


def add_camera(scene, camera: Camera, name: str = "VolViz Camera"):
    """A Blender camera object matching ``camera`` (made the scene camera)."""
    import bpy
    from mathutils import Matrix

    data = bpy.data.cameras.new(name)
    # Set sensor_fit before the angle, or Blender recomputes the FOV.
    data.sensor_fit = "HORIZONTAL"
    p = camera.projection
    data.clip_start = float(p[2, 3] / (p[2, 2] - 1.0)) if not camera.is_orthographic else _ortho_near(p)
    data.clip_end = float(p[2, 3] / (p[2, 2] + 1.0)) if not camera.is_orthographic else _ortho_far(p)
    if camera.is_orthographic:
        data.type = "ORTHO"
        data.ortho_scale = camera.ortho_width
    else:
        data.type = "PERSP"
        data.angle = camera.fov_x
    obj = bpy.data.objects.new(name, data)
    obj.matrix_world = Matrix(camera.camera_to_world.tolist())
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.render.resolution_x = camera.width
    scene.render.resolution_y = camera.height
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    return obj


def _ortho_near(p):
    # p22 = -2/(f-n), p23 = -(f+n)/(f-n)  =>  n = (p23 + 1) / p22
    return float((p[2, 3] + 1.0) / p[2, 2])


def _ortho_far(p):
    return float((p[2, 3] - 1.0) / p[2, 2])


def camera_from_blender(scene, camera_obj=None) -> Camera:
    """The core Camera of a Blender camera object at the scene's render size."""
    if camera_obj is None:
        camera_obj = scene.camera
    render = scene.render
    width = max(1, round(render.resolution_x * render.resolution_percentage / 100))
    height = max(1, round(render.resolution_y * render.resolution_percentage / 100))
    depsgraph = scene.view_layers[0].depsgraph if hasattr(scene.view_layers[0], "depsgraph") else None
    projection = camera_obj.calc_matrix_camera(
        depsgraph, x=width, y=height, scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y
    )
    return Camera(np.array(camera_obj.matrix_world), np.array(projection), width, height)


def set_world_color(scene, rgb, strength: float = 1.0) -> None:
    """A constant world background (an environment light of that radiance)."""
    import bpy

    world = scene.world or bpy.data.worlds.new("VolViz World")
    scene.world = world
    if world.node_tree is None:
        world.use_nodes = True
    background = world.node_tree.nodes.get("Background")
    if background is None:
        background = world.node_tree.nodes.new("ShaderNodeBackground")
        output = world.node_tree.nodes.get("World Output") or world.node_tree.nodes.new("ShaderNodeOutputWorld")
        world.node_tree.links.new(background.outputs["Background"], output.inputs["Surface"])
    background.inputs["Color"].default_value = (*[float(c) for c in rgb], 1.0)
    background.inputs["Strength"].default_value = float(strength)


def fov_degrees(camera: Camera) -> float:
    return math.degrees(camera.fov_x)


def reset_to_empty_scene():
    """A new empty file from factory startup, keeping the preferences (and so the add-on) loaded."""
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True, use_factory_startup=True)
    return bpy.context.scene


def add_sun(scene, direction, irradiance, name: str = "VolViz Sun"):
    """A sun whose light travels along ``direction`` with ``irradiance`` (r, g, b) W/m^2.

    Its angular size is 0 (a point on the sky), as Mitsuba's directional light."""
    import bpy
    from mathutils import Vector

    strength = max(float(c) for c in irradiance)
    data = bpy.data.lights.new(name, type="SUN")
    data.energy = strength
    data.color = tuple(float(c) / strength for c in irradiance) if strength > 0 else (1.0, 1.0, 1.0)
    data.angle = 0.0
    obj = bpy.data.objects.new(name, data)
    # The sun shines along its local -Z.
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = (-Vector(direction)).to_track_quat("Z", "Y")
    scene.collection.objects.link(obj)
    return obj


def suns_of(scene) -> list:
    """(direction of travel (3,), irradiance (r, g, b)) of every visible sun."""
    from mathutils import Vector

    suns = []
    for obj in scene.objects:
        if obj.type == "LIGHT" and obj.data.type == "SUN" and not obj.hide_render:
            direction = np.array(obj.matrix_world.to_3x3() @ Vector((0.0, 0.0, -1.0)))
            suns.append(
                (
                    tuple(direction / np.linalg.norm(direction)),
                    tuple(float(c) * obj.data.energy for c in obj.data.color),
                )
            )
    return suns


def add_point_light(scene, position, power: float, color=(1.0, 1.0, 1.0), name: str = "VolViz Point"):
    """A point light of ``power`` watts (radius 0: a true point, as Mitsuba's)."""
    import bpy

    data = bpy.data.lights.new(name, type="POINT")
    data.energy = float(power)
    data.color = tuple(float(c) for c in color)
    data.shadow_soft_size = 0.0
    obj = bpy.data.objects.new(name, data)
    obj.location = tuple(float(c) for c in position)
    scene.collection.objects.link(obj)
    return obj


def point_lights_of(scene, power_to_intensity: float) -> list:
    """(position (3,), intensity (r, g, b) W/sr) of every visible point light."""
    lights = []
    for obj in scene.objects:
        if obj.type == "LIGHT" and obj.data.type == "POINT" and not obj.hide_render:
            intensity = tuple(float(c) * obj.data.energy / power_to_intensity for c in obj.data.color)
            lights.append((tuple(obj.matrix_world.translation), intensity))
    return lights
