"""Blender scene pieces built from core values: cameras, lights and the world, and
the render-ready scene an import leaves: a camera framing every VolViz volume and a
world and lights from a small set of looks."""

from __future__ import annotations

import math

import numpy as np

from ...core.camera import DEFAULT_FOV_X, DEFAULT_VIEW_DIRECTION, Camera, fit_points, ortho_far, ortho_near
from ...core.render_choices import DEFAULT_LOOK, LOOK_NONE, LOOKS, Look  # noqa: F401  (the looks, here as before)
from .volume_object import is_volviz_volume


def add_camera(scene, camera: Camera, name: str = "VolViz Camera"):
    """A Blender camera object matching ``camera`` (made the scene camera)."""
    import bpy

    obj = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    scene.collection.objects.link(obj)
    return place_camera(scene, obj, camera)


def place_camera(scene, obj, camera: Camera):
    """Make the camera object ``obj`` and the scene's image size match ``camera``; the scene camera."""
    from mathutils import Matrix

    data = obj.data
    # Set sensor_fit before the angle, or Blender recomputes the FOV.
    data.sensor_fit = "HORIZONTAL"
    p = camera.projection
    data.clip_start = float(p[2, 3] / (p[2, 2] - 1.0)) if not camera.is_orthographic else ortho_near(p)
    data.clip_end = float(p[2, 3] / (p[2, 2] + 1.0)) if not camera.is_orthographic else ortho_far(p)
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
    obj.matrix_world = Matrix(camera.camera_to_world.tolist())
    scene.camera = obj
    scene.render.resolution_x = camera.width
    scene.render.resolution_y = camera.height
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    return obj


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


def _aim(obj, position, direction) -> None:
    """Place a light at ``position`` shining along ``direction`` (Blender lights shine along local -Z)."""
    from mathutils import Vector

    obj.location = tuple(float(c) for c in position)
    obj.rotation_mode = "QUATERNION"
    obj.rotation_quaternion = (-Vector(direction)).to_track_quat("Z", "Y")


def add_spot_light(
    scene, position, direction, power: float, spot_size: float, color=(1.0, 1.0, 1.0), name: str = "VolViz Spot"
):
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


def add_area_light(
    scene,
    position,
    direction,
    power: float,
    size,
    shape: str = "RECTANGLE",
    color=(1.0, 1.0, 1.0),
    name: str = "VolViz Area",
):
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


LOOK_SUN = "VolViz Key Light"


def apply_look(scene, name: str) -> None:
    """Set the scene's world and key light from ``LOOKS[name]`` (the key light is one
    object, reused on the next import; the user's own lights are never touched)."""
    import bpy

    if name == LOOK_NONE:
        return
    look = LOOKS[name]
    set_world_color(scene, look.world, 1.0)
    sun = bpy.data.objects.get(LOOK_SUN)
    if look.sun <= 0:
        return
    if sun is None or sun.type != "LIGHT":
        sun = add_sun(scene, (0.0, 0.0, -1.0), (look.sun,) * 3, name=LOOK_SUN)
    elif sun.name not in scene.objects:
        scene.collection.objects.link(sun)
    sun.data.energy = look.sun
    direction = np.array([0.3, 0.2, -1.0])
    if scene.camera is not None:
        # From above and behind the camera's right shoulder: lit faces towards the viewer.
        m = np.array(scene.camera.matrix_world)
        forward, right = -m[:3, 2], m[:3, 0]
        direction = forward + 0.5 * right + np.array([0.0, 0.0, -1.0])
    _aim(sun, (0.0, 0.0, 0.0), tuple(direction / np.linalg.norm(direction)))


def volume_corners(scene) -> np.ndarray | None:
    """(8 n, 3) world corners of the boxes of every VolViz volume the scene renders
    (``volume_object.box_corners``); None if none."""
    from .volume_object import box_corners

    scene.view_layers[0].update()  # Volume bounds are known once the depsgraph has loaded the grids
    boxes = []
    for obj in scene.objects:
        if is_volviz_volume(obj) and not obj.hide_render:
            boxes.append(box_corners(obj))
    return np.concatenate(boxes) if boxes else None


def frame_camera(scene, corners=None, resolution=None, direction=None, fov_x=None):
    """Aim the scene camera (one is added when the scene has none) so that every VolViz
    volume fills the view (``fit_points``: the boxes' corners as close as they stay in view,
    a margin left), clip start and end around them; keeps the camera's lens and its
    direction of view unless ``fov_x`` (radians) or ``direction`` (from the volumes towards
    the camera) is given. ``resolution``: (width, height) (default: the scene's)."""
    corners = volume_corners(scene) if corners is None else np.asarray(corners)
    if corners is None:
        return scene.camera
    width, height = resolution or (scene.render.resolution_x, scene.render.resolution_y)
    obj = scene.camera
    if obj is None or obj.type != "CAMERA":
        view = DEFAULT_VIEW_DIRECTION if direction is None else direction
        lens = DEFAULT_FOV_X if fov_x is None else fov_x
        return add_camera(scene, fit_points(corners, width, height, direction=view, fov_x=lens))
    m = np.array(obj.matrix_world)
    data = obj.data
    data.sensor_fit = "HORIZONTAL"
    if fov_x is None:
        fov_x = data.angle if data.type == "PERSP" else DEFAULT_FOV_X
    data.type = "PERSP"
    view = m[:3, 2] if direction is None else direction
    percentage = scene.render.resolution_percentage  # the user's render size stays theirs
    place_camera(scene, obj, fit_points(corners, width, height, direction=view, fov_x=fov_x))
    scene.render.resolution_percentage = percentage
    return obj


def render_ready(scene, look: str = DEFAULT_LOOK, corners=None, resolution=None) -> None:
    """The camera framing every volume and the world and light of ``look``: F12 shows the data."""
    frame_camera(scene, corners, resolution)
    apply_look(scene, look)
