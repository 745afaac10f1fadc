"""The scene as values, for every renderer that is not Cycles itself: the VolViz
volumes placed in the world with their transfer functions, the camera, the world
(a colour or an environment map) and the lights, read once into the bpy-free
``ReferenceScene`` that Mitsuba, the emission-absorption reference and the
preview compositing take. Blender's conventions are converted here, in one place
(a point light's watts to radiant intensity, an area light's to radiance, sRGB
environment maps to linear)."""

from __future__ import annotations

import bpy
import numpy as np

from ...core.camera import Camera
from ...core.color_space import srgb_to_linear
from ...core.effects import Effects
from ...core.errors import VolVizError
from ...core.volume import Volume
from ...reference.mitsuba_scene import AreaLight, Medium, PointLight, ReferenceScene, SpotLight, Sun, overlapping_media
from .scene_lights import (
    POINT_POWER_TO_INTENSITY,
    area_lights_of,
    point_lights_of,
    spot_lights_of,
    suns_of,
    world_color,
)
from .tf_settings import transfer_function_of
from .vdb_read import read_vdb
from .volume_object import is_volviz_volume


def volviz_objects(scene) -> list:
    return [o for o in scene.objects if is_volviz_volume(o) and not o.hide_render]


def _up_to_date(scene) -> None:
    """Bring world matrices up to date: an object or camera moved by a script keeps its old
    ``matrix_world`` until the depsgraph is evaluated (Cycles evaluates it; we must too)."""
    for layer in scene.view_layers:
        layer.update()


def placed_volume(obj) -> Volume:
    """The object's grid with its transform applied (world placement)."""
    grid = read_vdb(bpy.path.abspath(obj.data.filepath), obj.volviz.field_name or None)[0]
    return Volume(grid.data, np.array(obj.matrix_world) @ grid.index_to_world, grid.field_name, grid.units)


def emission_question(scene) -> ReferenceScene:
    """An emission-style volume's question for the emission-absorption reference: its placed
    grid, TF, the camera and the world colour seen through it (no scattering is simulated:
    the emission style's colour is emitted, its albedo 0)."""
    _up_to_date(scene)
    obj = volviz_objects(scene)[0]
    _check_reference_camera(scene)
    if world_environment_map(scene) is not None:
        raise VolVizError("the emission check composites over a plain world colour, not a map", element="world")
    return ReferenceScene(
        placed_volume(obj), transfer_function_of(obj.volviz), camera_from_blender(scene), world_color(scene)
    )


def render_effects(scene) -> Effects:
    """What a final render of the scene simulates: the scattering-style volumes' scattering
    (single, or multiple where one asks for it) and the emission-style volumes' emission;
    a scene of scattering volumes alone asks what the reference check asks."""
    objects = volviz_objects(scene)
    scattering = [o for o in objects if o.volviz.style == "scattering"]
    if scattering and len(scattering) == len(objects):
        return reference_scene_of(scene).effects
    level = "none"
    if scattering:
        level = "multiple" if any(o.volviz.multiple_scattering for o in scattering) else "single"
    return Effects(emission=bool(objects), scattering=level, environment=True)


def _check_reference_camera(scene) -> None:
    """The scene has a camera, and a pinhole one: the reference checks compare pinhole
    views, and a camera with depth of field would have Cycles blur what Mitsuba's sensor
    (and the EA reference) draw sharp."""
    if scene.camera is None:
        raise VolVizError("the scene has no camera", element="scene")
    camera_obj = scene.camera
    if camera_obj.data.dof.use_dof:
        raise VolVizError(
            "has depth of field on: the reference check compares pinhole views (Cycles would blur what Mitsuba "
            "draws sharp); turn it off for the check",
            element=camera_obj.name,
        )


def reference_scene_of(scene) -> ReferenceScene:
    """The scene's VolViz volumes, their TFs, the camera, world and lights, as the renderers'
    common question."""
    _up_to_date(scene)
    objects = volviz_objects(scene)
    if not objects:
        raise VolVizError("the reference check needs a VolViz volume; the scene has none", element="scene")
    for obj in objects:
        if obj.volviz.is_labels:
            raise VolVizError("label maps are not checked against Mitsuba (its media take a TF)", element=obj.name)
        if obj.volviz.style != "scattering":
            raise VolVizError(
                "the Mitsuba check needs the scattering style (Mitsuba's media do not emit; a single "
                "emission-style volume is checked against volviz_ea)",
                element=obj.name,
            )
    obj = objects[0]
    _check_reference_camera(scene)
    suns = suns_of(scene)
    if len(suns) > 1:
        raise VolVizError(f"the reference check handles one sun, the scene has {len(suns)}", element="scene")
    spots = spot_lights_of(scene, POINT_POWER_TO_INTENSITY)
    for *_, blend in spots:
        if blend > 0:
            raise VolVizError(
                f"the reference check needs spot lights with Blend 0 (this one has {blend:g}): Blender's smooth "
                "edge and Mitsuba's linear one differ in shape",
                element="spot light",
            )
    placed = placed_volume(obj)
    more = tuple(Medium(placed_volume(o), transfer_function_of(o.volviz), o.volviz.anisotropy) for o in objects[1:])
    pair = overlapping_media([placed, *(m.volume for m in more)])
    if pair is not None:
        raise VolVizError(
            f"the boxes of {objects[pair[0]].name!r} and {objects[pair[1]].name!r} overlap: Mitsuba does not nest "
            "media, so the check needs volumes apart",
            element="scene",
        )
    sky = world_environment_map(scene)
    return ReferenceScene(
        placed,
        transfer_function_of(obj.volviz),
        camera_from_blender(scene),
        world_color(scene) if sky is None else (0.0, 0.0, 0.0),
        sun=Sun(*suns[0]) if suns else None,
        anisotropy=obj.volviz.anisotropy,
        multiple_scattering=any(o.volviz.multiple_scattering for o in objects),
        points=tuple(PointLight(*light) for light in point_lights_of(scene, POINT_POWER_TO_INTENSITY)),
        spots=tuple(SpotLight(*spot[:4]) for spot in spots),
        areas=tuple(AreaLight(*area) for area in area_lights_of(scene)),
        environment_map=sky,
        more_media=more,
    )


def camera_from_blender(scene, camera_obj=None, *, depsgraph=None, camera_to_world=None, shift_x=None) -> Camera:
    """The core Camera of a Blender camera object at the scene's render size.

    depsgraph : a render's evaluated depsgraph (the camera then is its evaluated copy: an
    animation's frame); default the scene's first view layer's.
    camera_to_world, shift_x : one eye of a stereo pair (``RenderEngine.camera_model_matrix``
    and ``camera_shift_x`` after ``active_view_set``) instead of the camera's own.
    """
    if camera_obj is None:
        camera_obj = scene.camera
    if camera_obj.data.type == "PANO":
        # calc_matrix_camera gives a panoramic camera a perspective matrix: drawn through it,
        # the preview would show another view than Cycles' F12.
        raise VolVizError(
            f"is a panoramic camera ({camera_obj.data.panorama_type.lower().replace('_', ' ')}): "
            "VolViz's preview, its scale bar and the reference checks draw through perspective and "
            "orthographic cameras; render it with Cycles, or make the camera perspective",
            element=camera_obj.name,
        )
    render = scene.render
    width = max(1, round(render.resolution_x * render.resolution_percentage / 100))
    height = max(1, round(render.resolution_y * render.resolution_percentage / 100))
    if depsgraph is None and hasattr(scene.view_layers[0], "depsgraph"):
        depsgraph = scene.view_layers[0].depsgraph
    projection = np.array(
        camera_obj.calc_matrix_camera(
            depsgraph, x=width, y=height, scale_x=render.pixel_aspect_x, scale_y=render.pixel_aspect_y
        )
    )
    if shift_x is not None and shift_x != camera_obj.data.shift_x:
        projection = _shifted(projection, camera_obj.data, shift_x - camera_obj.data.shift_x, width, height)
    matrix = camera_obj.matrix_world if camera_to_world is None else camera_to_world
    return Camera(np.array(matrix), projection, width, height)


def _shifted(projection: np.ndarray, lens, delta: float, width: int, height: int) -> np.ndarray:
    """``projection`` with the lens shifted ``delta`` more along x: Blender's shift is a
    fraction of the sensor-fit side (in NDC 2 shift fit / width, as Blender's own
    projection has it: added to P[0, 2] for a perspective camera, taken from P[0, 3] for an
    orthographic one)."""
    fit = {"HORIZONTAL": width, "VERTICAL": height}.get(lens.sensor_fit, max(width, height))
    ndc = 2.0 * delta * fit / width
    shifted = projection.copy()
    if lens.type == "ORTHO":
        shifted[0, 3] -= ndc
    else:
        shifted[0, 2] += ndc
    return shifted


LINEAR_COLOR_SPACES = ("Linear Rec.709", "Non-Color", "Linear", "Linear CIE-XYZ E", "Raw")


def world_environment_map(scene) -> np.ndarray | None:
    """The world's equirectangular Environment Texture times the Background strength, as
    (H, W, 3) linear radiance with row 0 at the top; None for a plain colour world.

    Handles Environment Texture -> Background Color with no vector mapping; anything else
    linked into the Background is refused with the node named."""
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
        rgb = srgb_to_linear(rgb).astype(np.float32)
    elif space not in LINEAR_COLOR_SPACES:
        raise VolVizError(f"colour space {space!r} of the environment image is not handled", element=image.name)
    return np.ascontiguousarray(rgb * float(background.inputs["Strength"].default_value))
