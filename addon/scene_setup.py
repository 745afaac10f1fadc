"""Blender scene pieces built from core values: cameras and the world."""

from __future__ import annotations

import math

import numpy as np

from ..core.camera import Camera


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
    # Lens shift, in units of the width (horizontal fit): the projection's off-axis terms.
    aspect = camera.height / camera.width
    if camera.is_orthographic:
        data.type = "ORTHO"
        data.ortho_scale = camera.ortho_width
        data.shift_x, data.shift_y = float(-p[0, 3] / 2.0), float(-p[1, 3] / 2.0 * aspect)
    else:
        data.type = "PERSP"
        data.angle = camera.fov_x
        data.shift_x, data.shift_y = float(p[0, 2] / 2.0), float(p[1, 2] / 2.0 * aspect)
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

    strength = max(float(c) for c in irradiance)
    data = bpy.data.lights.new(name, type="SUN")
    data.energy = strength
    data.color = tuple(float(c) / strength for c in irradiance) if strength > 0 else (1.0, 1.0, 1.0)
    data.angle = 0.0
    obj = bpy.data.objects.new(name, data)
    _aim(obj, (0.0, 0.0, 0.0), direction)  # a sun's place does not matter, its direction does
    scene.collection.objects.link(obj)
    return obj


def suns_of(scene) -> list:
    """(direction of travel (3,), irradiance (r, g, b)) of every visible sun."""
    return [
        (_shine_direction(obj), tuple(float(c) * obj.data.energy for c in obj.data.color))
        for obj in _visible_lights(scene, "SUN")
    ]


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
    for obj in _visible_lights(scene, "POINT"):
        intensity = tuple(float(c) * obj.data.energy / power_to_intensity for c in obj.data.color)
        lights.append((tuple(obj.matrix_world.translation), intensity))
    return lights


def _aim(obj, position, direction) -> None:
    """Place a light at ``position`` shining along ``direction`` (Blender lights shine along local -Z)."""
    from mathutils import Vector

    obj.location = tuple(float(c) for c in position)
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = (-Vector(direction)).to_track_quat("Z", "Y")


def add_spot_light(scene, position, direction, power: float, spot_size: float, color=(1.0, 1.0, 1.0),
                   name: str = "VolViz Spot"):  # fmt: skip
    """A spot light of ``power`` watts, cone of full angle ``spot_size`` (radians), hard edge
    (blend 0) and radius 0, as Mitsuba's ``spot``."""
    import bpy

    data = bpy.data.lights.new(name, type="SPOT")
    data.energy = float(power)
    data.color = tuple(float(c) for c in color)
    data.spot_size = float(spot_size)
    data.spot_blend = 0.0
    data.shadow_soft_size = 0.0
    obj = bpy.data.objects.new(name, data)
    _aim(obj, position, direction)
    scene.collection.objects.link(obj)
    return obj


def add_area_light(scene, position, direction, power: float, size, shape: str = "RECTANGLE",
                   color=(1.0, 1.0, 1.0), name: str = "VolViz Area"):  # fmt: skip
    """An area light of ``power`` watts, ``size`` (x, y) metres (diameters for DISK and
    ELLIPSE), emitting along ``direction`` from its front side."""
    import bpy

    data = bpy.data.lights.new(name, type="AREA")
    data.energy = float(power)
    data.color = tuple(float(c) for c in color)
    data.shape = shape
    data.size, data.size_y = (float(s) for s in size)
    obj = bpy.data.objects.new(name, data)
    _aim(obj, position, direction)
    scene.collection.objects.link(obj)
    return obj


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
        spots.append((tuple(obj.matrix_world.translation), _shine_direction(obj), intensity,
                      0.5 * float(obj.data.spot_size), float(obj.data.spot_blend)))  # fmt: skip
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


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


LINEAR_COLOR_SPACES = ("Linear Rec.709", "Non-Color", "Linear", "Linear CIE-XYZ E", "Raw")


def world_environment_map(scene) -> np.ndarray | None:
    """The world's equirectangular Environment Texture times the Background strength, as
    (H, W, 3) linear radiance with row 0 at the top; None for a plain colour world.

    Handles Environment Texture -> Background Color with no vector mapping; anything else
    linked into the Background is refused with the node named."""
    from ..core.errors import VolVizError

    world = scene.world
    if world is None or world.node_tree is None or "Background" not in world.node_tree.nodes:
        return None
    background = world.node_tree.nodes["Background"]
    color = background.inputs["Color"]
    if not color.is_linked:
        return None
    node = color.links[0].from_node
    if node.bl_idname != "ShaderNodeTexEnvironment" or node.projection != "EQUIRECTANGULAR":
        raise VolVizError(
            f"the world's Background colour comes from {node.name!r}; only an equirectangular Environment "
            "Texture (or a plain colour) can be translated",
            element="world",
        )
    if node.inputs["Vector"].is_linked or background.inputs["Strength"].is_linked:
        raise VolVizError("the environment texture's mapping or strength is driven by nodes", element=node.name)
    image = node.image
    if image is None or image.size[0] == 0:
        raise VolVizError("the environment texture has no image (or it cannot be read)", element=node.name)
    width, height = image.size
    pixels = np.empty(width * height * image.channels, dtype=np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(height, width, image.channels)[::-1, :, :3].astype(np.float32)  # Blender rows: bottom up
    space = image.colorspace_settings.name
    if space == "sRGB":
        rgb = _srgb_to_linear(rgb).astype(np.float32)
    elif space not in LINEAR_COLOR_SPACES:
        raise VolVizError(f"colour space {space!r} of the environment image is not handled", element=image.name)
    return np.ascontiguousarray(rgb * float(background.inputs["Strength"].default_value))


def set_world_environment(scene, rgb_map: np.ndarray, path, strength: float = 1.0) -> None:
    """An equirectangular sky from a (H, W, 3) linear array (row 0 at the top), saved to
    ``path`` (OpenEXR) so the .blend keeps it."""
    import bpy

    from .image_files import save_exr

    set_world_color(scene, (1.0, 1.0, 1.0), strength)
    image = bpy.data.images.load(str(save_exr(path, rgb_map).resolve()))
    image.colorspace_settings.name = "Linear Rec.709"
    nodes = scene.world.node_tree.nodes
    texture = nodes.new("ShaderNodeTexEnvironment")
    texture.image = image
    scene.world.node_tree.links.new(texture.outputs["Color"], nodes["Background"].inputs["Color"])
