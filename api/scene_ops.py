"""What ``volviz.Scene`` does to the session's Blender scene (runs in the session).

The session holds one open Blender file, so one library Scene at a time: each new or opened
Scene is a new generation, and a call with an older one's number is refused (its objects
are gone) rather than editing the scene that replaced it."""

from __future__ import annotations

import shutil
from pathlib import Path

from ..core import defaults
from ..core.errors import OptionError, SessionError

_generation = 0
_camera_set = False  # the user placed the camera: adding volumes no longer frames it


def _scene(generation: int):
    import bpy

    if generation != _generation:
        raise SessionError(
            "this Scene was replaced by a later one (the session holds one Blender scene at a time)", element="Scene"
        )
    return bpy.context.scene


def new_scene() -> int:
    """An empty scene (the startup file's cube, light and camera are not the user's)."""
    global _generation, _camera_set
    from ..addon.bridge.render_setup import DEFAULT_ENGINE, set_up_engine
    from ..addon.bridge.scene_setup import reset_to_empty_scene

    set_up_engine(reset_to_empty_scene(), DEFAULT_ENGINE)  # F12 and render() alike from the start
    _generation += 1
    _camera_set = False
    return _generation


def open_scene(path) -> int:
    """A saved .blend file as the session's scene."""
    global _generation, _camera_set
    from ..addon.bridge.scene_files import open_scene as open_blend

    open_blend(path)
    _generation += 1
    _camera_set = True  # a saved scene's camera is its author's
    return _generation


def add_volumes(generation, volumes, vdb_path, *, tf=None, preset=defaults.PRESET, style=defaults.STYLE) -> list:
    """Volumes (in memory) written to ``vdb_path`` and linked as VolViz volume objects (all
    or none), the camera framing them unless it was placed; the objects' names."""
    from ..addon.bridge.import_grid import GridRead, make_grid_objects
    from ..addon.bridge.vdb_write import write_vdb
    from ..core.label_maps import label_masks
    from ..core.value_statistics import value_statistics
    from ..core.vdb_placement import magnified_for_vdb
    from ..core.volume_tf import default_transfer_function

    scene = _scene(generation)
    volumes = [magnified_for_vdb(v) for v in volumes]
    statistics = [value_statistics(v) for v in volumes]
    tfs = [tf or default_transfer_function(v, preset, st) for v, st in zip(volumes, statistics, strict=True)]
    Path(vdb_path).parent.mkdir(parents=True, exist_ok=True)
    write_vdb(vdb_path, [*volumes, *(mask for v in volumes if v.labels for mask in label_masks(v))])
    read = GridRead(Path(vdb_path), volumes, tfs, statistics, Path(vdb_path), "custom" if tf is not None else preset)
    names = make_grid_objects(read, scene.collection, style)
    _framed(scene)
    return names


def add_file(generation, path, vdb_path, *, tf=None, preset=defaults.PRESET, style=defaults.STYLE, **options) -> list:
    """A file VolViz reads imported as ``volviz import-grid`` does (its VDB at ``vdb_path``; an
    OpenVDB file linked where it is), the camera framing it unless it was placed."""
    from ..addon.bridge.import_grid import import_grid

    scene = _scene(generation)
    result = import_grid(path, vdb_path, style=style, collection=scene.collection, preset=preset, tf=tf, **options)
    _framed(scene)
    return result.object_names


def _framed(scene) -> None:
    from ..addon.bridge.scene_setup import DEFAULT_LOOK, frame_camera, render_ready

    if _camera_set:
        return
    if scene.camera is None:
        render_ready(scene, DEFAULT_LOOK)
    else:
        frame_camera(scene)


def set_resolution(generation, width: int, height: int) -> None:
    from ..addon.bridge.scene_files import set_render_size

    set_render_size(_scene(generation), (int(width), int(height)), 100)


def frame(generation, direction=None, fov=None) -> None:
    """The camera framing every volume, looking along -``direction`` (from the volumes'
    centre towards the camera; default the camera's own), ``fov`` degrees wide (default the
    camera's lens)."""
    global _camera_set
    import math

    from ..addon.bridge.scene_setup import frame_camera, volume_corners

    scene = _scene(generation)
    corners = volume_corners(scene)
    if corners is None:
        raise OptionError("the scene has no volumes to frame", element="Scene.frame")
    _camera_set = True
    frame_camera(scene, corners, direction=direction, fov_x=None if fov is None else math.radians(fov))


def set_camera(generation, camera) -> None:
    """The scene camera made ``camera`` (a ``core.camera.Camera``: view, projection, size)."""
    global _camera_set
    from ..addon.bridge.scene_setup import add_camera, place_camera

    scene = _scene(generation)
    _camera_set = True
    if scene.camera is None:
        add_camera(scene, camera)
    else:
        place_camera(scene, scene.camera, camera)


def camera_of(generation):
    """The scene camera as a ``core.camera.Camera`` (None without one)."""
    from ..addon.bridge.scene_snapshot import camera_from_blender

    scene = _scene(generation)
    if scene.camera is None:
        return None
    scene.view_layers[0].update()  # the camera's lens as set, not the depsgraph's last evaluation
    return camera_from_blender(scene)


def orbit(generation, degrees: float, first: int, last: int) -> None:
    """A turntable of the camera over frames ``first``..``last`` (the scene's range set to them)."""
    from ..addon.bridge import keyframes
    from ..addon.bridge.scene_files import set_frame_range

    scene = _scene(generation)
    if scene.camera is None:
        raise OptionError("the scene has no camera to turn (add a volume or set the camera)", element="Scene.orbit")
    if last <= first:
        raise OptionError(f"an orbit needs frames first < last, got {first}..{last}", element="Scene.orbit")
    keyframes.key_orbit(scene, degrees, (first, last))
    set_frame_range(scene, first, last)


def add_light(generation, kind: str, *, direction=None, position=None, power=None, color=(1.0, 1.0, 1.0)) -> str:
    """A sun (``direction`` it shines along, ``power`` W/m^2) or a point light (``position``,
    ``power`` W); its object's name."""
    from ..addon.bridge.scene_setup import add_point_light, add_sun

    scene = _scene(generation)
    if kind == "sun":
        if direction is None:
            raise OptionError("a sun needs the direction it shines along", element="Scene.add_light")
        power = 1.0 if power is None else float(power)
        return add_sun(scene, tuple(direction), tuple(power * c for c in color)).name
    if kind == "point":
        if position is None:
            raise OptionError("a point light needs its position", element="Scene.add_light")
        return add_point_light(scene, tuple(position), 100.0 if power is None else float(power), tuple(color)).name
    raise OptionError(f"a light is 'sun' or 'point', got {kind!r}", element="Scene.add_light")


def set_look(generation, name: str) -> None:
    from ..addon.bridge.scene_setup import LOOK_NONE, LOOKS, apply_look

    if name not in LOOKS and name != LOOK_NONE:
        raise OptionError(f"unknown look {name!r} (known: {', '.join((*LOOKS, LOOK_NONE))})", element="Scene.look")
    apply_look(_scene(generation), name)


def save(generation, blend, engine=None, preset=None, volumes_folder=None) -> str:
    """The scene saved as ``blend``, F12 set up for ``engine`` (default the command line's) and
    the render preset; the VDB files of its volumes copied into ``volumes_folder`` (beside
    the .blend) where they lay in the session's work folder, and linked relatively."""
    import bpy

    from ..addon.bridge.render_setup import DEFAULT_ENGINE, set_up_engine
    from ..addon.bridge.scene_files import save_as
    from ..core.terminal import captured_output

    scene = _scene(generation)
    blend = Path(blend).resolve()
    if blend.suffix.lower() != ".blend":
        raise OptionError("a scene is saved as a .blend file", path=blend, element="Scene.save")
    work = None if volumes_folder is None else Path(volumes_folder[0]).resolve()
    target = blend.parent / f"{blend.stem}_volumes"
    for volume in bpy.data.volumes:
        source = Path(bpy.path.abspath(volume.filepath)).resolve()
        if work is not None and work in source.parents:
            target.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / source.name)
            volume.filepath = str(target / source.name)
    set_up_engine(scene, engine or DEFAULT_ENGINE, preset)
    blend.parent.mkdir(parents=True, exist_ok=True)
    save_as(blend)
    with captured_output():  # Blender's report of the paths it changed
        bpy.ops.file.make_paths_relative()  # now that the file has a place: the volumes beside it move with it
    return str(save_as(blend))


def render(generation, engine: str, spp: int | None, frames, out=None, **options):
    """The frames rendered with ``engine`` (``api.rendering.render_scene``: to ``out``, a film,
    a cluster, or as arrays without ``out``); (outputs, seconds per frame)."""
    import bpy

    from .rendering import render_scene

    scene = _scene(generation)
    if scene.camera is None:
        raise OptionError("the scene has no camera to render through", element="camera")
    if engine == "preview" and spp is not None:
        raise OptionError("the preview engine takes no spp (it marches rays, one per pixel)", element="spp")
    frames = [scene.frame_current] if frames is None else list(frames)
    spp = defaults.RENDER_SPP if spp is None else int(spp)
    return render_scene(scene, engine, spp, frames, out, blend=bpy.data.filepath or None, **options)


def check(generation, engine="mitsuba", spp=defaults.CHECK_SPP, runs=defaults.CHECK_RUNS, out="out/check", **options):
    """``volviz check`` on the Scene's scene (``check_scene``)."""
    return check_scene(_scene(generation), engine, spp, runs, out, **options)


def check_scene(
    scene,
    engine="mitsuba",
    spp=defaults.CHECK_SPP,
    runs=defaults.CHECK_RUNS,
    out="out/check",
    detect=defaults.CHECK_DETECT_BIAS,
    max_runs=defaults.CHECK_MAX_RUNS,
    keep_runs=False,
) -> dict:
    """Cycles against Mitsuba within noise (``engine`` mitsuba: ``detect`` the bias of the
    image mean to be seen, runs added up to ``max_runs``), or the lit preview against Cycles
    (preview); the report, its verdict PASS, FAIL or INCONCLUSIVE. A progress bar."""
    from ..addon.bridge.render_check import run_check
    from ..core.progress import run_with_progress

    if engine == "preview":
        from ..addon.bridge.lit_check import lit_check_steps

        return run_with_progress(lit_check_steps(scene, spp, runs, out), "check preview")
    if detect < 0 or detect >= 1:
        raise OptionError(f"--detect takes a fraction in [0, 1) (0: exactly --runs), got {detect}", element="--detect")
    return run_check(scene, spp, runs, out, detect=detect or None, max_runs=max_runs, keep_runs=keep_runs)


def describe(generation) -> dict:
    """What the scene holds, for its text and Jupyter views."""
    from ..addon.bridge.volume_object import is_volviz_volume

    scene = _scene(generation)
    return {
        "volumes": [o.name for o in scene.objects if is_volviz_volume(o)],
        "camera": scene.camera.name if scene.camera else None,
        "resolution": (scene.render.resolution_x, scene.render.resolution_y),
        "frames": (scene.frame_start, scene.frame_end),
        "engine": scene.render.engine,
    }
