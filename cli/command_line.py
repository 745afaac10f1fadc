"""The ``volviz`` command line.

Registered with ``bpy.utils.register_cli_command`` (so ``blender -c volviz ...``
works in a full Blender) and called by the repository's ``./volviz`` script
inside the bpy module. Every subcommand takes ``--json`` and then prints one
JSON object as its last stdout line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ..addon.bridge.volume_object import is_volviz_volume
from ..core import defaults
from ..core.camera import DEFAULT_FOV_X, DEFAULT_VIEW_DIRECTION
from ..core.errors import VolVizError
from ..core.lighting import DEFAULT_SHADOW_RESOLUTION, GRADIENT_METHODS, MAX_LIGHTS, Light, Lights, Shading, parse_light
from ..core.preview_settings import PREVIEW_MODES
from ..core.progress import run_with_progress
from ..core.sph_deposit import MAX_BOX_H, QUALITY_PRESETS, DepositSettings, quality_settings
from ..core.sph_kernels import KERNELS
from ..core.terminal import captured_output
from ..core.transfer_function import PRESET_POINTS, REVERSED, preset_names

PRESETS = preset_names()
PRESET_HELP = (
    f"transfer-function preset: {', '.join(PRESET_POINTS)}; add {REVERSED} for its colours reversed (viridis{REVERSED})"
)
KERNEL_NAMES = tuple(KERNELS)
PREVIEW_SIZE = (512, 512)
RENDER_SPP = defaults.RENDER_SPP
DEFAULT_FOV_DEGREES = round(math.degrees(DEFAULT_FOV_X), 6)


def _read_options(args) -> dict:
    """Reader keyword arguments from the shared input options."""
    options = {
        "format_name": args.format,
        "voxel_size": args.voxel_size,
        "origin": args.origin,
        "field_name": args.field,
        "nonfinite": args.nonfinite,
        "scale": args.scale,
    }
    if args.series_uid:
        options["series_uid"] = args.series_uid
    if getattr(args, "time_step", None) is not None:
        options["time_step"] = args.time_step
    if getattr(args, "level", None) is not None:
        options["level"] = args.level
    if args.shape is not None:
        options.update(
            shape=tuple(args.shape), dtype=args.dtype, byte_order=args.byte_order, header_bytes=args.header_bytes
        )
    elif args.format == "raw":
        raise VolVizError("raw input needs --shape NX NY NZ and --dtype", path=args.input)
    return options


def _load_tf(args):
    from ..core.transfer_function import TransferFunction

    return TransferFunction.from_json(args.tf) if getattr(args, "tf", None) else None


def _several_dicom_series(args) -> list:
    """The DICOM series of a folder given to ``info`` without --series-uid, when it holds several."""
    from ..core.readers import format_for
    from ..core.readers.dicom_series import dicom_series_in

    path = Path(args.input)
    if args.series_uid or not path.is_dir() or args.format not in (None, "dicom"):
        return []
    if args.format is None and format_for(path).name != "dicom":
        return []
    found = dicom_series_in(path)
    return found if len(found) > 1 else []


def cmd_info(args) -> dict:
    from ..addon.bridge.grid_import import read_volumes
    from ..core.value_statistics import value_statistics

    t = time.perf_counter()
    options = _read_options(args)
    several = _several_dicom_series(args)
    if several:
        # A folder of several series: list them (choose one with --series-uid), read none.
        for summary in several:
            print(f"series {summary.describe()}")
        return {
            "command": "info",
            "inputs": {"file": str(args.input)},
            "outputs": {},
            "series": [summary.as_dict() for summary in several],
            "grids": [],
            "timings": {"read": time.perf_counter() - t},
        }
    volumes = read_volumes(args.input, **options, sparse=True, progress=True)  # a VDB cloud: its bricks' stats
    levels = _multiscale_levels(args)
    for k, shape in enumerate(levels):
        print(f"level {k}: {shape}")
    grids = []
    for v in volumes:
        stats = value_statistics(v)
        grids.append(
            {
                **v.stats().as_dict(),
                "source_dtype": v.source_dtype,
                "masked_voxels": v.masked_voxels,
                "robust_range": list(stats.robust_range()),
                "histogram": list(stats.histogram),
            }
        )
    return {
        "command": "info",
        "inputs": {"file": str(args.input)},
        "outputs": {},
        "grids": grids,
        **({"levels": [list(shape) for shape in levels]} if levels else {}),
        "timings": {"read": time.perf_counter() - t},
    }


def _multiscale_levels(args) -> list:
    """An OME-Zarr image's level shapes, finest first ([] for every other file)."""
    from ..addon.bridge.grid_import import is_vdb
    from ..core.readers import format_for
    from ..core.readers.ome_zarr import levels_of, read_ome_zarr

    if is_vdb(args.input, args.format) or format_for(args.input, args.format).read is not read_ome_zarr:
        return []
    return levels_of(args.input)


def cmd_import_grid(args) -> dict:

    from ..addon.bridge.grid_import import import_grid
    from ..addon.bridge.scene_setup import reset_to_empty_scene

    t = time.perf_counter()
    scene = reset_to_empty_scene()  # the startup file's cube, light and camera are not the user's
    if args.labels and args.tf:
        raise VolVizError("a label map is coloured per label: --tf would be ignored", element="--labels")
    out = args.out
    if Path(out).is_dir():  # a folder: a unique name in it, as the import dialog's Output does
        from ..addon.ui.output_paths import import_output

        out = import_output(args.input, str(out) + "/")
    result = import_grid(
        args.input,
        out,
        preset=args.preset,
        tf=_load_tf(args),
        collection=scene.collection,
        labels=True if args.labels else None,
        **_read_options(args),
    )
    outputs = {"vdb": str(result.vdb_path), "objects": result.object_names}
    if args.blend:
        _save_scene(scene, args)
        outputs["blend"] = str(args.blend)
    return {
        "command": "import-grid",
        "inputs": {
            "file": str(args.input),
            "format": args.format,
            "voxel_size": args.voxel_size,
            "origin": args.origin,
        },
        "outputs": outputs,
        "grids": [
            {**v.stats().as_dict(), "masked_voxels": v.masked_voxels, "labels": v.labels} for v in result.volumes
        ],
        "transfer_functions": [tf.as_dict() for tf in result.tfs],
        "timings": {"import": time.perf_counter() - t},
    }


def cmd_tf(args) -> dict:
    from ..core.transfer_function import preset, preset_range

    value_range = tuple(args.range) if args.range else preset_range(args.preset) or (0.0, 1.0)
    tf = preset(args.preset, value_range, args.max_extinction, args.log_scale)
    tf.to_json(args.out)
    return {
        "command": "tf",
        "inputs": {"preset": args.preset},
        "outputs": {"tf": str(args.out)},
        "transfer_function": tf.as_dict(),
        "timings": {},
    }


def _vector(text: str, flag: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise VolVizError(f"{flag} takes x,y,z (three comma-separated numbers), got {text!r}", element="command line")
    return values


CAMERA_VIEW_OPTIONS = {"eye": "--eye", "target": "--target", "up": "--up", "fov": "--fov", "ortho": "--ortho"}
CAMERA_VIEW_OPTIONS.update(view="--view", width="--width", height="--height")


def _camera_file(path):
    """The camera of a JSON file: its "camera" object (a --json report's) or the file's own,
    with camera_to_world and projection (4x4, OpenGL) and width and height in pixels."""
    from ..core.camera import Camera

    path = Path(path)
    try:
        data = json.loads(path.read_text())
        data = data.get("camera", data)
        return Camera(
            np.array(data["camera_to_world"], dtype=np.float64),
            np.array(data["projection"], dtype=np.float64),
            int(data["width"]),
            int(data["height"]),
        )
    except OSError as err:
        raise VolVizError(f"cannot read the camera: {err.strerror}", path=path, element="--camera") from None
    except (ValueError, KeyError, TypeError, AttributeError) as err:
        raise VolVizError(
            "a camera file holds camera_to_world and projection (4x4) and width and height "
            f'(as --json reports give under "camera"): {err!r}',
            path=path,
            element="--camera",
        ) from None


def _camera_for(volume, args):
    """The camera the options describe: a camera file, or by default one that frames the volume."""
    from ..core.camera import view_camera

    given = [flag for name, flag in CAMERA_VIEW_OPTIONS.items() if getattr(args, name) is not None]
    if args.camera is not None:
        if given:
            raise VolVizError(f"--camera sets the whole view; {', '.join(given)} would be ignored", element="--camera")
        return _camera_file(args.camera)
    return view_camera(
        volume.world_corners(),
        PREVIEW_SIZE[0] if args.width is None else args.width,
        PREVIEW_SIZE[1] if args.height is None else args.height,
        eye=_vector(args.eye, "--eye") if args.eye else None,
        target=_vector(args.target, "--target") if args.target else None,
        up=_vector(args.up or "0,0,1", "--up"),
        direction=args.view or DEFAULT_VIEW_DIRECTION,
        fov_x=math.radians(args.fov if args.fov is not None else DEFAULT_FOV_DEGREES),
        ortho_width=args.ortho,
    )


def cmd_preview(args) -> dict:
    from ..addon.bridge.grid_import import default_transfer_function
    from ..addon.bridge.image_files import save_image
    from ..addon.bridge.preview_render import preview_resources
    from ..addon.bridge.vdb_files import read_vdb_preview
    from ..core.preview_settings import PreviewSettings
    from ..gpu_shaders.gpu_context import init_gpu
    from ..gpu_shaders.raymarch import render_offscreen

    init_gpu()  # the GPU's texture limit chooses between a dense texture and a brick atlas
    volume = read_vdb_preview(args.input, args.grid, progress=True)  # the bar on stderr
    tf = _load_tf(args) or default_transfer_function(volume, args.preset)
    camera = _camera_for(volume, args)
    info = init_gpu()
    iso = args.iso if args.iso is not None else float(np.mean(tf.value_range))
    shaded, lit = _lighting_of(args, camera)
    surfaces = _isosurfaces(args, tf)
    settings = PreviewSettings(
        mode=args.mode,
        samples_per_voxel=args.step,
        iso_value=iso,
        isosurfaces=surfaces,
        jitter=args.jitter,
        clip_planes=_clip_planes(args.clip_plane),
        shaded=shaded,
        lit=lit,
    )
    t = time.perf_counter()
    resources, level = preview_resources(volume, tf, args.texture)
    upload = time.perf_counter() - t
    render_offscreen(resources, camera, settings)  # compiles the variant; not timed
    t = time.perf_counter()
    image = render_offscreen(resources, camera, settings)
    draw = time.perf_counter() - t
    timings = {"upload": upload, "render": draw}
    if lit is not None:
        # The transmittance volume again (the frame above reused it): its recompute's cost.
        resources.clear_shadow()
        t = time.perf_counter()
        render_offscreen(resources, camera, settings)
        timings["shadow_volume"] = max(time.perf_counter() - t - draw, 0.0)
    legends = _preview_legends(args, volume, tf, camera)
    outputs = {"image": str(args.out)}
    if args.stereo is not None:
        image, outputs = _stereo_outputs(args, resources, settings, camera, legends)
    elif legends:
        from ..addon.bridge.legends import composite_into

        image = composite_into(image, legends)
        save_image(args.out, image)
    else:
        save_image(args.out, image)
    return {
        "command": "preview",
        "inputs": {
            "file": str(args.input),
            "mode": args.mode,
            "samples_per_voxel": args.step,
            "iso": iso,
            "isosurfaces": [list(s) for s in settings.isosurfaces],
            "clip_planes": [list(p) for p in settings.clip_planes],
            "stereo": args.stereo,
            "texture": resources.precision,
            "lighting": "shaded" if shaded else "lit" if lit else "none",
            **({"shading": asdict(shaded)} if shaded else {}),
            **({"lights": asdict(lit)} if lit else {}),
        },
        "outputs": outputs,
        "grids": [volume.stats().as_dict()],
        "gpu": info.as_dict(),
        "level": level,
        **({"sparse": _sparse_summary(resources)} if resources.sparse else {}),
        "transfer_function": tf.as_dict(),
        "camera": {
            "camera_to_world": camera.camera_to_world.tolist(),
            "projection": camera.projection.tolist(),
            "width": camera.width,
            "height": camera.height,
        },
        "image": {
            "mean_rgb": [float(v) for v in image[..., :3].mean(axis=(0, 1))],
            "mean_alpha": float(image[..., 3].mean()),
        },
        "timings": timings,
    }


def _open_scene(path):
    import bpy

    path = Path(path)
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    if path.suffix.lower() != ".blend":
        raise VolVizError("a scene is a .blend file (import-grid --blend or the demo write one)", path=path)
    with captured_output():  # Blender's "Read blend" log line
        bpy.ops.wm.open_mainfile(filepath=str(path.resolve()))
    return bpy.context.scene


def _frames(text: str | None, scene) -> list:
    if text is None:
        return [scene.frame_current]
    try:
        first, _, last = text.partition("-")
        frames = list(range(int(first), int(last or first) + 1))
    except ValueError:
        frames = []
    if not frames:
        raise VolVizError(f"--frames takes a or a-b with a <= b, got {text!r}", element="command line")
    return frames


def _clip_planes(texts) -> tuple:
    """--clip-plane NX,NY,NZ,D (repeated): world planes; the side where n.p + d >= 0 stays."""
    from ..core.preview_settings import MAX_CLIP_PLANES

    planes = []
    for text in texts or ():
        try:
            plane = tuple(float(v) for v in text.split(","))
        except ValueError:
            plane = ()
        if len(plane) != 4 or not all(math.isfinite(v) for v in plane) or not any(plane[:3]):
            raise VolVizError(
                f"--clip-plane takes NX,NY,NZ,D (a non-zero normal and an offset, finite), got {text!r}",
                element="--clip-plane",
            )
        planes.append(plane)
    if len(planes) > MAX_CLIP_PLANES:
        raise VolVizError(f"at most {MAX_CLIP_PLANES} clip planes, got {len(planes)}", element="--clip-plane")
    return tuple(planes)


def stereo_path(out, layout: str) -> Path:
    """Where a stereo layout goes beside ``out``: ``frame.png`` -> ``frame_anaglyph.png``."""
    out = Path(out)
    return out if layout == "side_by_side" else out.with_name(f"{out.stem}_{layout}{out.suffix}")


def _stereo_outputs(args, resources, settings, camera, legends):
    """The stereo pair of --stereo SEPARATION: side by side (left eye on the left) at --out,
    a red-cyan anaglyph (red from the left eye, green and blue from the right) beside it."""
    from ..addon.bridge.image_files import save_image
    from ..addon.bridge.legends import composite_into
    from ..core import stereo
    from ..gpu_shaders.raymarch import render_stereo

    if not (math.isfinite(args.stereo) and args.stereo > 0):
        raise VolVizError(
            f"--stereo takes the eyes' separation in world units (> 0), got {args.stereo}", element="--stereo"
        )
    left, right = render_stereo([(resources, np.eye(4), settings)], camera, args.stereo)
    left, right = composite_into(left, legends), composite_into(right, legends)
    pair = stereo.side_by_side(left, right)
    outputs = {}
    for layout, image in (("side_by_side", pair), ("anaglyph", stereo.anaglyph(left, right))):
        outputs[layout] = str(save_image(stereo_path(args.out, layout), image))
    outputs["image"] = outputs["side_by_side"]
    return pair, outputs


def _sparse_summary(resources) -> dict:
    """How a sparse volume was drawn: its stored bricks, the share of the box they are, and
    the bytes of its atlas and index beside those of a dense texture of the box."""
    volume = resources.volume
    return {
        "stored_bricks": len(volume.coords),
        "brick_fill": volume.fill,
        "texture_bytes": resources.volume_tex_bytes,
        "dense_bytes": volume.dense_bytes,
    }


def _preview_legends(args, volume, tf, camera):
    """The colour bar (of the grid's TF, titled with its name and units) and the scale bar
    (at the volume's centre, in the file's lengths: its magnification divided out) that
    --legend and --scale-bar ask for, laid out to fit the image as the renders' and the
    viewport's are (``core.legend.lay_out``); a ``LegendLayout``, what had no room in it
    reported as a note on stderr."""
    from ..core.legend import ColorBarSpec, file_units_per_pixel, lay_out, scale_bar_unit

    bars = []
    if args.legend:
        title = args.legend_title or (f"{volume.field_name} ({volume.units})" if volume.units else volume.field_name)
        bars.append(ColorBarSpec(tf, title))
    units = None
    if args.scale_bar:
        units = file_units_per_pixel(camera, volume.world_corners().mean(axis=0), volume.magnification)
    unit = scale_bar_unit(getattr(volume, "world_unit", ""))  # particles kept in their file's Mpc: "10 Mpc"
    legends = lay_out((camera.width, camera.height), bars, units, args.legend_corner or "top_right", unit=unit)
    for note in legends.notes:
        print(f"note: {note}", file=sys.stderr)
    return legends


def _cut_scene(scene, planes) -> None:
    """--clip-plane on render: an Empty per plane, cutting every VolViz volume of the scene
    (the preview, Cycles and EEVEE alike, as the UI's clip planes do)."""
    from ..addon.bridge.clip_planes import MAX_PLANE_OBJECTS, attach_clip_plane, plane_empty
    from ..addon.bridge.object_material import refresh_material

    if not planes:
        return
    volumes = [o for o in scene.objects if is_volviz_volume(o)]
    empties = [plane_empty(scene.collection, p, f"--clip-plane {n + 1}") for n, p in enumerate(planes)]
    for obj in volumes:
        for empty in empties:
            if not attach_clip_plane(obj, empty):
                raise VolVizError(
                    f"{obj.name} would have more than {MAX_PLANE_OBJECTS} clip planes", element="--clip-plane"
                )
        refresh_material(obj)


def _render_frames_to(scene, args, spp: int, frames: list, out: str, denoise: bool):
    """(image paths, seconds per frame rendered) of ``frames`` rendered to ``out``: here, or on
    a Dask cluster with --scheduler or --workers."""
    from ..addon.bridge.reference_check import render_frames

    if args.scheduler or args.workers:
        return _render_on_farm(scene, args, spp, frames, out, denoise)
    steps = render_frames(scene, args.engine, spp, frames, out, args.legend, args.scale_bar, denoise)
    return run_with_progress(steps, f"render {args.engine}")


def _render_on_farm(scene, args, spp: int, frames: list, out: str, denoise: bool):
    """The frames rendered on a Dask cluster (--scheduler, or a local one of --workers), one
    task a frame, from a copy of the scene as this command has set it up (saved beside the
    scene, so its relative paths hold, and removed after)."""
    import bpy

    from ..addon.bridge.dask_bake import open_client
    from ..addon.bridge.reference_check import frame_targets
    from ..addon.bridge.render_farm import farm_frames

    source = Path(args.scene).resolve()
    copy = source.with_name(f".{source.stem}.volviz-farm.blend")
    with captured_output():
        bpy.ops.wm.save_as_mainfile(filepath=str(copy), copy=True)
    render = scene.render
    options = {
        "resolution": (render.resolution_x, render.resolution_y),
        "percentage": render.resolution_percentage,
        "denoise": denoise,
        "legend": args.legend,
        "scale": args.scale_bar,
        "skip_existing": not render.use_overwrite,
    }
    targets = frame_targets(out, frames)
    for path in targets.values():
        path.parent.mkdir(parents=True, exist_ok=True)
    client, cluster = open_client(args.scheduler, args.workers)
    try:
        steps = farm_frames(client, copy, args.engine, spp, frames, targets, options)
        paths, seconds = run_with_progress(steps, f"render {args.engine} on Dask")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
        copy.unlink(missing_ok=True)
    return list(paths.values()), [seconds[f] for f in sorted(seconds)]


def _render_movie(scene, args, spp: int, frames: list, denoise: bool):
    """The frames rendered to PNGs in a temporary folder, then encoded as the film --out at
    --fps (default the scene's), refused before the first frame when it cannot be written."""
    import tempfile

    from ..addon.bridge.movie_output import check_movie_output, encode_movie

    render = scene.render
    width = round(render.resolution_x * render.resolution_percentage / 100)
    height = round(render.resolution_y * render.resolution_percentage / 100)
    fps = args.fps if args.fps is not None else render.fps
    check_movie_output(args.out, width, height, fps)
    with tempfile.TemporaryDirectory(prefix="volviz-film-") as tmp:
        images, timings = _render_frames_to(scene, args, spp, frames, str(Path(tmp) / "####.png"), denoise)
        encode_movie(images, args.out, fps)
    return [str(args.out)], timings


def cmd_render(args) -> dict:
    from ..addon.bridge.movie_output import is_movie

    scene = _open_scene(args.scene)
    if scene.camera is None:
        raise VolVizError("the scene has no camera to render through", path=args.scene, element="camera")
    preset = None
    if args.render_preset is not None:
        from ..addon.bridge.render_setup import RENDER_PRESETS

        preset = RENDER_PRESETS[args.render_preset]
        scene.render.resolution_percentage = preset.percentage
        scene.cycles.volume_biased = preset.volume_step_rate is not None  # kept by each frame's set-up
        scene.cycles.volume_step_rate = preset.volume_step_rate or scene.cycles.volume_step_rate
    _set_image_size(scene, args)
    frames = _frames(args.frames, scene)
    if args.engine == "preview" and args.spp is not None:
        raise VolVizError("the preview engine takes no --spp (it marches rays, one per pixel)", element="--spp")
    spp = args.spp if args.spp is not None else preset.samples if preset else RENDER_SPP
    _cut_scene(scene, _clip_planes(args.clip_plane))
    if args.orbit is not None:
        key_moves(scene, args)  # over --frames, before they render
    if args.legend_title:
        scene.volviz_legend.title = args.legend_title
    if args.legend_corner:
        scene.volviz_legend.corner = args.legend_corner
    denoise = bool(preset and preset.denoise and args.engine == "cycles")
    if args.no_overwrite:
        scene.render.use_overwrite = False
    if is_movie(args.out):
        outputs, timings = _render_movie(scene, args, spp, frames, denoise)
    else:
        outputs, timings = _render_frames_to(scene, args, spp, frames, args.out, denoise)
    return {
        "command": "render",
        "inputs": {
            "scene": str(args.scene),
            "engine": args.engine,
            "spp": spp,
            "frames": frames,
            "denoised": "OpenImageDenoise" if denoise else None,
        },
        "outputs": {"images": outputs},
        "timings": {"frames": timings},
    }


def _set_image_size(scene, args) -> None:
    """--resolution W H and --percentage on the scene's render size."""
    if args.resolution is not None:
        if min(args.resolution) < 1:
            raise VolVizError(f"--resolution takes W H >= 1, got {args.resolution}", element="--resolution")
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
    if args.percentage is not None:
        if not 1 <= args.percentage <= 10000:
            raise VolVizError(f"--percentage takes 1..10000, got {args.percentage}", element="--percentage")
        scene.render.resolution_percentage = args.percentage


def _literal(text: str) -> str:
    """``text`` for an argparse help string (which formats with %): its percent signs kept."""
    return text.replace("%", "%%")


def _add_orbit(parser) -> None:
    parser.add_argument(
        "--orbit",
        type=float,
        default=None,
        metavar="DEGREES",
        help="turn the camera this far about the vertical axis through the volumes' centre over --frames, "
        "keeping its framing (whole turns loop: the last frame stops one step short)",
    )


def _add_image_size(parser) -> None:
    parser.add_argument(
        "--resolution", type=int, nargs=2, default=None, metavar=("W", "H"), help="image size (default: the scene's)"
    )
    parser.add_argument("--percentage", type=int, default=None, help="render size in percent (default: the scene's)")


def _path_points(scene, text: str) -> np.ndarray:
    """--path: a curve object of the scene by name, or a CSV/text file of x,y,z rows."""
    import bpy

    from ..addon.bridge.keyframes import path_of_curve

    if text in bpy.data.objects:
        return path_of_curve(bpy.data.objects[text])
    path = Path(text)
    if not path.is_file():
        raise VolVizError("neither a curve object of the scene nor a file of x,y,z rows", path=text, element="--path")
    try:
        points = np.loadtxt(path, delimiter="," if path.suffix.lower() == ".csv" else None, ndmin=2)
    except ValueError as err:
        raise VolVizError(f"not a table of x,y,z numbers ({err})", path=path, element="--path") from None
    if points.shape[1] != 3 or not np.all(np.isfinite(points)):
        raise VolVizError(f"needs finite x,y,z rows, got {points.shape[1]} columns", path=path, element="--path")
    return points


def _volume_named(scene, name: str | None):
    from ..addon.bridge.scene_snapshot import volviz_objects

    volumes = volviz_objects(scene)
    if name is not None:
        volumes = [o for o in volumes if o.name == name]
        if not volumes:
            raise VolVizError(f"the scene has no VolViz volume named {name!r}", element="--volume")
    if not volumes:
        raise VolVizError("the scene has no VolViz volume", element="scene")
    return volumes


def key_moves(scene, args) -> list[str]:
    """The keyframes the options of ``animate`` (and ``render --orbit``) ask for, over
    --frames; what was keyed, in words."""
    from ..addon.bridge import keyframes
    from ..core.camera import look_at

    first, last = _frames(args.frames, scene)[0], _frames(args.frames, scene)[-1]
    frames, keyed = (first, last), []
    moves = [m for m in ("orbit", "path", "to_view") if getattr(args, m, None) is not None]
    if len(moves) > 1:
        raise VolVizError("give one camera move: --orbit, --path or --to-view", element="command line")
    if args.orbit is not None:
        keyframes.key_orbit(scene, args.orbit, frames)
        keyed.append(f"camera: {args.orbit:g} degree turntable")
    if getattr(args, "path", None) is not None:
        keyframes.key_path(scene, _path_points(scene, args.path), frames, look_at_centre=args.look_at_centre)
        keyed.append(f"camera: along {args.path}")
    if getattr(args, "to_view", None) is not None:
        eye, target = (_vector(v, "--to-view") for v in args.to_view)
        end = look_at(eye, target, _vector(args.up or "0,0,1", "--up"))
        keyframes.key_between_views(scene, np.array(scene.camera.matrix_world), end, frames)
        keyed.append("camera: to the view from " + ",".join(f"{v:g}" for v in eye))
    for obj in _volume_named(scene, getattr(args, "volume", None)) if _look_moves(args) else []:
        if args.tf_range is not None:
            lo0, hi0, lo1, hi1 = args.tf_range
            keyframes.key_tf_range(obj, frames, (lo0, hi0), (lo1, hi1))
            keyed.append(f"{obj.name}: TF range")
        if args.tf_presets is not None:
            keyframes.key_preset_blend(obj, frames, *args.tf_presets)
            keyed.append(f"{obj.name}: {args.tf_presets[0]} to {args.tf_presets[1]}")
        if args.iso is not None:
            keyframes.key_iso(obj, frames, *args.iso)
            keyed.append(f"{obj.name}: iso value")
        if getattr(args, "time_speed", None) is not None:
            shown = keyframes.key_time_speed(obj, frames, args.time_speed)
            keyed.append(f"{obj.name}: {args.time_speed:g} time steps a frame (steps {shown[0]}..{shown[-1]})")
        if args.sweep_clip_plane is not None:
            plane = obj.volviz.clip_plane if obj.volviz.use_clip_plane else None
            if plane is None:
                raise VolVizError("--sweep-clip-plane moves the volume's clip plane; it has none", element=obj.name)
            keyframes.key_clip_plane(plane, frames, args.sweep_clip_plane)
            keyed.append(f"{obj.name}: clip plane swept {args.sweep_clip_plane:g} m")
    scene.frame_start, scene.frame_end = first, last
    return keyed


def _look_moves(args) -> bool:
    return any(
        getattr(args, m, None) is not None for m in ("tf_range", "tf_presets", "iso", "sweep_clip_plane", "time_speed")
    )


def cmd_animate(args) -> dict:
    import bpy

    scene = _open_scene(args.scene)
    if scene.camera is None:
        raise VolVizError("the scene has no camera", path=args.scene, element="camera")
    keyed = key_moves(scene, args)
    if not keyed:
        raise VolVizError(
            "nothing to animate: give --orbit, --path, --to-view, --tf-range, --tf-presets, --iso, "
            "--sweep-clip-plane or --time-speed",
            element="command line",
        )
    out = Path(args.out or args.scene)
    with captured_output():
        bpy.ops.wm.save_as_mainfile(filepath=str(out.resolve()))
    print("\n".join(keyed), file=sys.stderr)
    return {
        "command": "animate",
        "inputs": {"scene": str(args.scene), "frames": [scene.frame_start, scene.frame_end]},
        "keyed": keyed,
        "outputs": {"blend": str(out)},
    }


def cmd_check(args) -> dict:
    from ..addon.bridge.reference_check import run_check

    scene = _open_scene(args.scene)
    _set_image_size(scene, args)
    if args.engine == "preview":
        from ..addon.bridge.lit_check import lit_check_steps

        return run_with_progress(lit_check_steps(scene, args.spp, args.runs, args.out), "check preview")
    if args.detect < 0 or args.detect >= 1:
        raise VolVizError(
            f"--detect takes a fraction in [0, 1) (0: exactly --runs), got {args.detect}", element="--detect"
        )
    report = run_check(
        scene,
        args.spp,
        args.runs,
        args.out,
        detect=args.detect or None,
        max_runs=args.max_runs,
        keep_runs=args.keep_runs,
    )
    if not args.json:
        print(
            f"{report['verdict']}: relative difference {100 * report['relative_difference']:+.3f} %, "
            f"a bias of {100 * report['detectable_bias']:.2f} % would be seen ({report['runs']} runs at "
            f"{report['spp']} spp, {report['resolution'][0]}x{report['resolution'][1]})"
        )
    return report


def cmd_demo(args) -> dict:
    from .demo import run_demo

    return run_demo(args.out, grid_size=args.grid_size, resolution=args.resolution, samples=args.samples)


def cmd_study(args) -> dict:
    from .quality_study import describe_front, run_study

    result = run_study(args.out, only=args.only, quick=args.quick)
    if not args.json:
        for sweep in result["sweeps"]:
            print("\n".join(describe_front(sweep)))
    paths = result["paths"]
    return {
        "command": "study",
        "inputs": {"only": args.only, "quick": args.quick},
        "outputs": {
            "summary": paths["summary"],
            "study": paths["study"],
            **{f"{name}_csv": path for name, path in paths["csv"].items()},
            **{f"{name}_plot": path for name, path in paths["plots"].items() if path},
            **({"presets_record": result["record"]} if result["record"] else {}),
        },
        "machine": result["machine"],
        "sweeps": [s.as_dict() for s in result["sweeps"]],
        "timings": {s.name: sum(m.seconds for m in s.measurements) for s in result["sweeps"]},
    }


def _add_look(parser):
    """The options of a saved scene (--blend): its look, the engine it renders with and its preset."""
    from ..addon.bridge.render_setup import DEFAULT_ENGINE, ENGINES
    from ..addon.bridge.scene_setup import DEFAULT_LOOK, LOOK_NONE, LOOKS

    parser.add_argument(
        "--look",
        default=DEFAULT_LOOK,
        choices=(*LOOKS, LOOK_NONE),
        help=f"the world and key light of the --blend scene (default {DEFAULT_LOOK})",
    )
    parser.add_argument(
        "--render-engine",
        default=DEFAULT_ENGINE,
        choices=tuple(ENGINES),
        help="the engine F12 and Render Animation use in the --blend scene, set up to show what the preview "
        f"shows (preview: the VolViz engine; default {DEFAULT_ENGINE})",
    )
    _add_render_preset(parser, "of the --blend scene")


def _add_render_preset(parser, whose: str) -> None:
    from ..addon.bridge.render_setup import RENDER_PRESETS

    parser.add_argument(
        "--render-preset",
        default=None,
        choices=tuple(RENDER_PRESETS),
        help=f"samples, size and denoising {whose}: "
        + "; ".join(f"{k}: {_literal(p.description)}" for k, p in RENDER_PRESETS.items())
        + f" (default: {defaults.RENDER_SPP} samples, no denoising, the size as it is)",
    )


def _blend_scene(args):
    """An empty scene for the objects of a command given --blend (None without it)."""
    if not args.blend:
        return None
    from ..addon.bridge.scene_setup import reset_to_empty_scene

    return reset_to_empty_scene()


def _save_scene(scene, args, corners=None, resolution=None) -> None:
    """Frame the camera, apply the look, set the render engine up and save ``args.blend``."""
    import bpy

    from ..addon.bridge.render_setup import set_up_engine
    from ..addon.bridge.scene_setup import render_ready

    render_ready(scene, args.look, corners=corners, resolution=resolution)
    set_up_engine(scene, args.render_engine, args.render_preset)
    with captured_output():  # Blender's "Saved as" line
        bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.blend).resolve()))


def _isosurfaces(args, tf) -> tuple:
    """--isosurface VALUE[:R,G,B[:OPACITY]] (repeated): (value, rgb, opacity) each."""
    if not args.isosurface:
        return ()
    if args.mode != "iso":
        raise VolVizError(f"--isosurface draws in --mode iso, not {args.mode}", element="--isosurface")
    if args.iso is not None:
        raise VolVizError("--isosurface gives every surface; --iso would be ignored", element="--isosurface")
    surfaces = []
    for text in args.isosurface:
        parts = text.split(":")
        try:
            value = float(parts[0])
            rgb = tuple(float(c) for c in parts[1].split(",")) if len(parts) > 1 else None
            opacity = float(parts[2]) if len(parts) > 2 else 1.0
        except ValueError:
            parts = ()
        if not parts or len(parts) > 3 or (rgb is not None and len(rgb) != 3):
            raise VolVizError(f"--isosurface takes VALUE[:R,G,B[:OPACITY]], got {text!r}", element="--isosurface")
        if rgb is None:
            rgb = tuple(float(c) for c in tf.classify([value])[0][0])
        surfaces.append((value, rgb, opacity))
    return tuple(surfaces)


def _add_lighting_options(parser) -> None:
    light = parser.add_argument_group("lighting (composite mode)")
    how = light.add_mutually_exclusive_group()
    how.add_argument("--shading", action="store_true", help="Blinn-Phong shading from the field's gradients")
    how.add_argument(
        "--lit",
        action="store_true",
        help="single scattering of --light lights with shadows and the --world colour (the TF colour as albedo): "
        "the scattering style's Cycles frame with no volume bounces",
    )
    light.add_argument(
        "--gradient",
        default="auto",
        choices=GRADIENT_METHODS,
        help="--shading: central differences on the fly, a precomputed gradient texture (8 bytes a voxel), or auto "
        "(the texture up to 256 MB)",
    )
    light.add_argument(
        "--no-modulation", action="store_true", help="--shading: light flat regions too (no gradient-size weight)"
    )
    light.add_argument(
        "--shade-light",
        default=None,
        metavar="DX,DY,DZ",
        help="--shading: the world direction towards the light (default: a headlight from the eye)",
    )
    light.add_argument(
        "--light",
        action="append",
        default=None,
        metavar="KIND:X,Y,Z[,S]",
        help="--lit: sun:DX,DY,DZ[,STRENGTH] (direction of travel, W/m^2) or point:X,Y,Z[,POWER] (W), repeat for "
        f"up to {MAX_LIGHTS} (default: one sun of strength 3 from above the camera's left shoulder)",
    )
    light.add_argument(
        "--world", default=None, metavar="R,G,B", help="--lit: the world's constant radiance (default 0)"
    )
    light.add_argument("--anisotropy", type=float, default=0.0, help="--lit: Henyey-Greenstein g (default 0)")
    light.add_argument(
        "--shadow-resolution",
        type=int,
        default=DEFAULT_SHADOW_RESOLUTION,
        help=f"--lit: shadow voxels along the longest axis (default {DEFAULT_SHADOW_RESOLUTION})",
    )


def _lighting_of(args, camera):
    """(shaded, lit) of the preview's lighting options: a Shading, Lights or None each."""
    lit_only = [f for f, given in (("--light", args.light), ("--world", args.world)) if given]
    if not args.lit and (lit_only or args.anisotropy or args.shadow_resolution != DEFAULT_SHADOW_RESOLUTION):
        raise VolVizError("--light, --world, --anisotropy and --shadow-resolution go with --lit", element="--lit")
    if not args.shading and (args.shade_light or args.no_modulation or args.gradient != "auto"):
        raise VolVizError("--gradient, --no-modulation and --shade-light go with --shading", element="--shading")
    if (args.shading or args.lit) and args.mode != "composite":
        raise VolVizError(f"--shading and --lit light the composite mode, not --mode {args.mode}", element="--mode")
    if args.shading:
        direction = _vector(args.shade_light, "--shade-light") if args.shade_light else None
        return Shading(
            light_direction=direction, gradient=args.gradient, gradient_modulation=not args.no_modulation
        ), None
    if not args.lit:
        return None, None
    if args.light:
        lights = tuple(parse_light(text) for text in args.light)
    else:
        # A key light over the viewer's left shoulder: from behind the camera, above, left.
        right, up, back = (camera.camera_to_world[:3, c] for c in range(3))
        lights = (Light("sun", tuple(-(up - 0.5 * right + 0.7 * back)), 3.0),)
    world = _vector(args.world, "--world") if args.world else (0.0, 0.0, 0.0)
    return None, Lights(lights, world=world, anisotropy=args.anisotropy, shadow_resolution=args.shadow_resolution)


def _add_legend_options(parser) -> None:
    from ..core.legend import CORNERS

    parser.add_argument(
        "--legend", action="store_true", help="lay the TF's colour bar (ticks, name, units) over the image"
    )
    parser.add_argument("--scale-bar", action="store_true", help="lay a scale bar in world units over the image")
    parser.add_argument("--legend-title", default="", help="the colour bar's title (default: the field and its units)")
    parser.add_argument(
        "--legend-corner", default=None, choices=CORNERS, help="where the colour bar goes (default top_right)"
    )


def _add_json(parser):
    parser.add_argument("--json", action="store_true", help="print one JSON object as the last stdout line")


def _add_input(parser):
    from ..core.readers import FORMATS

    parser.add_argument("input", help="the grid file (or a folder, for DICOM series and slice stacks)")
    parser.add_argument(
        "--format",
        default=None,
        choices=sorted([*FORMATS, "vdb"]),
        help="the file format (default: from the extension)",
    )
    parser.add_argument("--field", default=None, help="only this field / array / grid (default: all)")
    parser.add_argument(
        "--voxel-size",
        type=float,
        nargs="+",
        default=None,
        metavar="S",
        help="override the voxel size: one value, or three for x y z (default: the file's, else 1)",
    )
    parser.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="override the world position of voxel (0, 0, 0) (default: the file's, else 0)",
    )
    parser.add_argument(
        "--series-uid", default=None, help="DICOM: the SeriesInstanceUID to read from a folder of several series"
    )
    parser.add_argument(
        "--time-step",
        type=int,
        default=None,
        metavar="K",
        help="4D files (NIfTI, MGH, PAR/REC, TIFF hyperstacks): the step to read, 0-based (default 0; "
        "info says how many)",
    )
    parser.add_argument(
        "--level",
        type=int,
        default=None,
        metavar="K",
        help="OME-Zarr: the multiscale level to read, 0 = the finest (default 0; info lists them)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=None,
        help="metres per length unit of the file's placement (default: from the unit the file states, "
        "mm -> 0.001; a file that states none is taken as metres)",
    )
    parser.add_argument(
        "--nonfinite",
        default="refuse",
        choices=("refuse", "mask"),
        help="NaN/Inf values: stop with an error (default) or mask them to 0",
    )
    raw = parser.add_argument_group("raw binary input")
    raw.add_argument("--shape", type=int, nargs=3, default=None, metavar=("NX", "NY", "NZ"))
    raw.add_argument("--dtype", default="uint8", help="numpy dtype name, e.g. uint16, float32 (default uint8)")
    raw.add_argument("--byte-order", default="little", choices=("little", "big"))
    raw.add_argument("--header-bytes", type=int, default=0)


def cmd_resample_sph(args) -> dict:
    from ..addon.bridge.particle_import import finish_particle_import, resample
    from ..core.particle_pipeline import ParticleSource
    from ..core.particle_readers.columns import parse_columns
    from ..core.sph_grid import parse_bounds

    if (args.resolution is None) == (args.voxel_size is None):
        if args.voxel_size is None:
            args.resolution = defaults.RESOLUTION
        else:
            raise VolVizError("give --resolution or --voxel-size, not both", element="command line")
    fields = tuple(f.strip() for f in args.fields.split(",") if f.strip())
    source = ParticleSource(
        str(args.input),
        args.format,
        parse_columns(args.columns),
        args.part_type,
        args.smoothing,
        args.neighbours,
    )
    explicit = {}  # the knobs given on the command line override the --quality preset
    if args.level_h is not None:
        explicit["level_h"] = args.level_h if args.level_h > 0 else float("inf")
    if args.box_h is not None:
        explicit["box_h"] = args.box_h
    if args.subsamples is not None:
        explicit["subsamples"] = args.subsamples
    settings = quality_settings(
        args.quality, kernel=args.kernel, normalize=args.normalize, min_weight=args.min_weight, **explicit
    )
    result = resample(
        source,
        args.backend,
        show_progress=True,
        fields=fields,
        settings=settings,
        resolution=args.resolution,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
    )
    scene = _blend_scene(args)
    result = finish_particle_import(
        result,
        path=args.input,
        source=source,
        settings=settings,
        vdb_path=args.out,
        collection=scene.collection if scene else None,
        log_scale=args.log_scale,
    )
    outputs = {"vdb": str(result.vdb_path)}
    if scene is not None:
        _save_scene(scene, args)
        outputs.update(blend=str(args.blend), objects=result.object_names)
    report = result.report.as_dict()
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    print(
        f"mass on grid / total - 1 = {report['mass_error']:.3g}; {report['particles_outside']} particles outside",
        file=sys.stderr,
    )
    return {
        "command": "resample-sph",
        "inputs": {
            "file": str(args.input),
            "fields": list(fields),
            "kernel": args.kernel,
            "backend": args.backend,
            "quality": args.quality,
            "box_h": settings.box_h,
            "level_h": None if settings.level_h == float("inf") else settings.level_h,
            "subsamples": settings.subsamples,
        },
        "outputs": outputs,
        "grid": {
            "origin": list(result.grid.origin),
            "voxel_size": list(result.grid.spacing),
            "shape": list(result.grid.shape),
        },
        "grids": [v.stats().as_dict() for v in result.volumes],
        "report": report,
        "timings": result.timings,
    }


def cmd_resample_fe(args) -> dict:
    from ..addon.bridge.mesh_import import convert, finish_mesh_import
    from ..core.sph_grid import parse_bounds

    if args.resolution is None and args.voxel_size is None:
        args.resolution = defaults.RESOLUTION
    fields = tuple(f.strip() for f in args.fields.split(",") if f.strip()) if args.fields else None
    result = convert(
        args.input,
        args.backend,
        show_progress=True,
        fields=fields,
        resolution=args.resolution,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        format_name=args.format,
        time_step=args.time_step,
    )
    scene = _blend_scene(args)
    result = finish_mesh_import(
        result, path=args.input, vdb_path=args.out, collection=scene.collection if scene else None
    )
    outputs = {"vdb": str(result.vdb_path)}
    if scene is not None:
        _save_scene(scene, args)
        outputs.update(blend=str(args.blend), objects=result.object_names)
    report = result.report.as_dict()
    for note in report["notes"]:
        print(f"note: {note}", file=sys.stderr)
    return {
        "command": "resample-fe",
        "inputs": {
            "file": str(args.input),
            "fields": [v.field_name for v in result.volumes],
            "backend": args.backend,
            "time_step": args.time_step,
        },
        "outputs": outputs,
        "grid": {
            "origin": list(result.grid.origin),
            "voxel_size": list(result.grid.spacing),
            "shape": list(result.grid.shape),
        },
        "grids": [{**v.stats().as_dict(), "active_voxels": report["active_voxels"]} for v in result.volumes],
        "report": report,
        "timings": result.timings,
    }


def cmd_bake(args) -> dict:

    from ..addon.bridge.volume_series import bake_series, make_volume_sequences
    from ..core.bake_options import BakeOptions
    from ..core.file_kinds import kind_of
    from ..core.sph_grid import parse_bounds
    from ..core.time_series import find_series

    kind = args.kind or kind_of(find_series(args.series)[0].path)
    ignored = (
        [flag for flag, value in (("--resolution", args.resolution), ("--bounds", args.bounds)) if value is not None]
        if kind == "grid"
        else (["--origin"] if args.origin is not None else [])
    )
    if ignored:
        use = "a grid series is placed by --voxel-size and --origin" if kind == "grid" else "--origin places grids"
        raise VolVizError(f"{', '.join(ignored)} would be ignored for a {kind} series ({use})", element="bake")
    options = BakeOptions(
        fields=tuple(f.strip() for f in args.fields.split(",") if f.strip()) if args.fields else None,
        resolution=args.resolution or defaults.RESOLUTION,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        backend=args.backend,
        origin=tuple(args.origin) if args.origin is not None else None,
    )
    client = cluster = None
    if args.scheduler or args.workers is not None:
        from ..addon.bridge.dask_bake import open_client

        client, cluster = open_client(args.scheduler, args.workers)
    try:
        result = bake_series(
            args.series,
            args.out,
            name=args.name,
            kind=args.kind,
            options=options,
            show_progress=True,
            client=client,
            stride=args.stride,
        )
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    outputs = {"folder": str(Path(args.out)), "first": str(result.files[0])}
    if args.blend:
        from ..addon.bridge.scene_setup import reset_to_empty_scene

        scene = reset_to_empty_scene()
        objects = make_volume_sequences(scene.collection, result, frame_start=args.frame_start, preset=args.preset)
        scene.frame_start, scene.frame_end = args.frame_start, args.frame_start + len(result.files) - 1
        _save_scene(scene, args, corners=np.concatenate(result.corners))  # framing every step's box
        outputs.update(blend=str(args.blend), object=objects[0].name, objects=[o.name for o in objects])
    print(f"{len(result.converted)} steps converted, {len(result.cached)} up to date", file=sys.stderr)
    return {
        "command": "bake",
        "inputs": {
            "series": str(args.series),
            "steps": len(result.files),
            "scheduler": args.scheduler,
            "workers": args.workers,
        },
        "outputs": outputs,
        "converted": result.converted,
        "cached": result.cached,
        "times": result.times,
        "files": [str(f) for f in result.files],
        "timings": result.timings,
    }


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="volviz", description="VolViz: scientific volumes in Blender")
    parser.add_argument(
        "--verbose", action="store_true", help="show Blender's set-up and the GPU driver's messages (EGL, Mesa)"
    )
    sub = parser.add_subparsers(dest="command", required=True)

    info = sub.add_parser("info", help="describe the grids of a file")
    _add_input(info)
    _add_json(info)
    info.set_defaults(func=cmd_info)

    imp = sub.add_parser("import-grid", help="import a grid file as an OpenVDB volume")
    _add_input(imp)
    imp.add_argument("--out", required=True, help="the .vdb file to write")
    imp.add_argument("--preset", default=defaults.PRESET, choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    imp.add_argument("--tf", default=None, help="a transfer function JSON file (overrides --preset)")
    imp.add_argument(
        "--labels",
        action="store_true",
        help="a label map (segmentation): integer IDs, never interpolated, a colour per label (a NIfTI label "
        "intent says so by itself)",
    )
    imp.add_argument(
        "--blend", default=None, help="also save a render-ready scene here (an empty scene, the volume framed)"
    )
    _add_look(imp)
    _add_json(imp)
    imp.set_defaults(func=cmd_import_grid)

    tf = sub.add_parser("tf", help="write a preset transfer function as JSON (to edit, or for --tf)")
    tf.add_argument("preset", choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    tf.add_argument("--out", required=True)
    tf.add_argument("--range", type=float, nargs=2, default=None, metavar=("MIN", "MAX"))
    tf.add_argument("--max-extinction", type=float, default=10.0, help="extinction at relative 1, per metre")
    tf.add_argument("--log-scale", action="store_true")
    _add_json(tf)
    tf.set_defaults(func=cmd_tf)

    prev = sub.add_parser("preview", help="render a .vdb with the GPU preview to a PNG or a linear EXR")
    prev.add_argument("input")
    prev.add_argument("--out", required=True, help="the image to write (.png: sRGB 8-bit, .exr: linear float)")
    prev.add_argument("--grid", default=None, help="grid name (default: the first float grid)")
    prev.add_argument("--width", type=int, default=None, help=f"image width (default {PREVIEW_SIZE[0]})")
    prev.add_argument("--height", type=int, default=None, help=f"image height (default {PREVIEW_SIZE[1]})")
    prev.add_argument(
        "--camera",
        default=None,
        metavar="JSON",
        help="the whole view from a file: camera_to_world, projection, width, height (a --json report's "
        '"camera", e.g. of a scene camera) instead of the options below',
    )
    prev.add_argument("--eye", default=None, metavar="X,Y,Z", help="camera position (default: framing the volume)")
    prev.add_argument("--target", default=None, metavar="X,Y,Z", help="point looked at (default: the volume's centre)")
    prev.add_argument("--up", default=None, metavar="X,Y,Z", help="up direction (default 0,0,1)")
    prev.add_argument(
        "--fov", type=float, default=None, help=f"horizontal field of view in degrees (default {DEFAULT_FOV_DEGREES:g})"
    )
    prev.add_argument(
        "--ortho",
        type=float,
        default=None,
        metavar="SCALE",
        help="orthographic view this many world units wide (instead of --fov)",
    )
    prev.add_argument(
        "--view",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="direction from the volume's centre to the default camera (default 1 -1.3 0.8)",
    )
    prev.add_argument("--mode", default="composite", choices=PREVIEW_MODES)
    prev.add_argument(
        "--step", "--samples-per-voxel", dest="step", type=float, default=2.0, help="ray samples per voxel (default 2)"
    )
    prev.add_argument("--iso", type=float, default=None, help="threshold of iso and dvt (default: mid-range)")
    prev.add_argument(
        "--isosurface",
        action="append",
        default=None,
        metavar="VALUE[:R,G,B[:OPACITY]]",
        help="--mode iso with several surfaces (repeat, up to 4): each a value, its colour (default: the TF's "
        "there) and opacity (default 1), composited front to back (instead of --iso)",
    )
    prev.add_argument("--jitter", action="store_true", help="randomise ray starts")
    prev.add_argument(
        "--texture",
        default="auto",
        choices=("auto", "float32", "half", "unorm16", "unorm8"),
        help="GPU texture precision (auto: float32 while it fits, 16-bit before halving; the others normalised "
        "to the data range)",
    )
    prev.add_argument(
        "--clip-plane",
        action="append",
        default=None,
        metavar="NX,NY,NZ,D",
        help="cut the volume by a world plane, keeping n.p + d >= 0 (repeat for several, up to 12)",
    )
    prev.add_argument(
        "--stereo",
        type=float,
        default=None,
        metavar="SEPARATION",
        help="a parallel stereo pair, the eyes this far apart (world units): OUT side by side, OUT_anaglyph red-cyan",
    )
    prev.add_argument("--preset", default=defaults.PRESET, choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    prev.add_argument("--tf", default=None, help="a transfer function JSON file (overrides --preset)")
    _add_lighting_options(prev)
    _add_legend_options(prev)
    _add_json(prev)
    prev.set_defaults(func=cmd_preview)

    animate = sub.add_parser(
        "animate", help="key a camera move and the look (TF, iso, clip plane) over frames; save the scene"
    )
    animate.add_argument("scene", help="a .blend file with VolViz volumes and a camera")
    animate.add_argument("--frames", required=True, metavar="A-B", help="the frame range the moves span")
    _add_orbit(animate)
    animate.add_argument(
        "--path",
        default=None,
        metavar="CURVE|FILE",
        help="fly the camera along a curve object of the scene, or the x,y,z rows of a CSV/text file (world units), "
        "at constant speed, looking ahead",
    )
    animate.add_argument("--look-at-centre", action="store_true", help="with --path: look at the volumes' centre")
    animate.add_argument(
        "--to-view", nargs=2, default=None, metavar=("EYE", "TARGET"), help="move the camera from its view to this one"
    )
    animate.add_argument("--up", default=None, metavar="X,Y,Z", help="--to-view's up direction (default 0,0,1)")
    animate.add_argument(
        "--tf-range", nargs=4, type=float, default=None, metavar=("MIN0", "MAX0", "MIN1", "MAX1"),
        help="the TF's value range from MIN0..MAX0 on the first frame to MIN1..MAX1 on the last",
    )  # fmt: skip
    animate.add_argument(
        "--tf-presets", nargs=2, default=None, metavar=("FIRST", "LAST"), help="blend the TF from one preset to another"
    )
    animate.add_argument("--iso", nargs=2, type=float, default=None, metavar=("FIRST", "LAST"), help="the iso value")
    animate.add_argument(
        "--sweep-clip-plane",
        type=float,
        default=None,
        metavar="METRES",
        help="move each volume's clip plane this far along its normal",
    )
    animate.add_argument(
        "--time-speed",
        type=float,
        default=None,
        metavar="STEPS",
        help="play a volume movie at this many time steps a frame (0.5: slow motion, each step held two frames)",
    )
    animate.add_argument("--volume", default=None, help="the volume whose look is keyed (default: every one)")
    animate.add_argument("--out", default=None, help="the .blend to write (default: the scene itself)")
    _add_json(animate)
    animate.set_defaults(func=cmd_animate)

    render = sub.add_parser("render", help="render a scene's frames with Cycles, EEVEE, Mitsuba or the preview")
    render.add_argument("scene", help="a .blend file with VolViz volumes and a camera")
    render.add_argument(
        "--engine",
        default="cycles",
        choices=("cycles", "eevee", "mitsuba", "preview"),
        help="preview: the VolViz engine (F12 with the GPU preview: every mode, clip box, slices)",
    )
    render.add_argument(
        "--out",
        required=True,
        help="image path (.png or .exr; # runs become the frame number), or a film (.mp4: H.264 through Blender's "
        "FFmpeg)",
    )
    render.add_argument("--fps", type=int, default=None, help="a film's frame rate (default: the scene's)")
    render.add_argument(
        "--no-overwrite",
        action="store_true",
        help="keep frames already on disk and render only the others (Blender's Output > Overwrite off; the "
        "scene's own setting is followed without it)",
    )
    farm = render.add_mutually_exclusive_group()
    farm.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="render the frames on this Dask scheduler's workers (they need this environment: bpy and VolViz)",
    )
    farm.add_argument(
        "--workers", type=int, default=None, help="render the frames on a local Dask cluster of N processes"
    )
    render.add_argument("--frames", default=None, metavar="A-B", help="frame range (default: the current frame)")
    render.add_argument(
        "--spp", type=int, default=None, help=f"samples per pixel (Cycles, EEVEE, Mitsuba; default {RENDER_SPP})"
    )
    _add_image_size(render)
    _add_render_preset(render, "of the frames (--spp and --percentage override it)")
    _add_orbit(render)
    render.add_argument(
        "--clip-plane",
        action="append",
        default=None,
        metavar="NX,NY,NZ,D",
        help="cut every VolViz volume by a world plane, keeping n.p + d >= 0 (repeatable; with the scene's own, "
        "up to 6 a volume)",
    )
    _add_legend_options(render)
    _add_json(render)
    render.set_defaults(func=cmd_render)

    check = sub.add_parser("check", help="render with Cycles and Mitsuba and test that they agree within noise")
    check.add_argument("scene", help="a .blend file with one VolViz volume (scattering style) and a camera")
    check.add_argument(
        "--engine",
        default="mitsuba",
        choices=("mitsuba", "preview"),
        help="what Cycles is checked against: Mitsuba within noise, or the lit preview checked against Cycles "
        "(single scattering; RMSE over the image's range, bound 2 %%)",
    )
    check.add_argument("--spp", type=int, default=32, help="samples per pixel of each run (default 32)")
    check.add_argument(
        "--runs",
        type=int,
        default=4,
        help="independent Cycles runs (and Mitsuba's) for the noise: the fewest, with --detect (default 4)",
    )
    check.add_argument(
        "--detect",
        type=float,
        default=defaults.CHECK_DETECT_BIAS,
        help=f"add runs until a relative bias of the image mean this large would be seen (with probability "
        f"{defaults.CHECK_DETECTION_POWER}; default {defaults.CHECK_DETECT_BIAS}: 1 %%; 0: exactly --runs); short "
        "of it after --max-runs the "
        "verdict is INCONCLUSIVE",
    )
    check.add_argument(
        "--max-runs",
        type=int,
        default=defaults.CHECK_MAX_RUNS,
        help=f"most runs per renderer (default {defaults.CHECK_MAX_RUNS})",
    )
    check.add_argument(
        "--keep-runs",
        action="store_true",
        help="also write every run's image (cycles_run_K.exr, and mitsuba_run_K.exr) into --out",
    )
    _add_image_size(check)
    check.add_argument("--out", default="out/check")
    _add_json(check)
    check.set_defaults(func=cmd_check)

    sph = sub.add_parser("resample-sph", help="resample SPH particles to an OpenVDB volume (GPU pass or CPU)")
    sph.add_argument(
        "input", type=Path, help="a particle file: .csv/.tsv, .npz, .hdf5 (SWIFT, Gadget), .vtu/.vtk/.vtp, .ply"
    )
    sph.add_argument("--out", required=True, help="the .vdb file to write (one grid per field)")
    sph.add_argument("--blend", default=None, help="also save a render-ready scene with the volume here")
    sph.add_argument(
        "--log-scale",
        action="store_true",
        help="the --blend volume's TF over log10 of the density (its positive values)",
    )
    _add_look(sph)
    sph.add_argument("--format", default=None, help="particle format (default: from the extension)")
    size = sph.add_mutually_exclusive_group()
    size.add_argument(
        "--resolution", type=int, default=None, help=f"voxels along the longest side (default {defaults.RESOLUTION})"
    )
    size.add_argument(
        "--voxel-size", type=float, nargs="+", default=None, metavar="S", help="voxel size (1 or 3 values)"
    )
    sph.add_argument("--columns", default=None, help="role=NAME,...: x, y, z, position, mass, h, density")
    sph.add_argument("--bounds", default=None, help="x0,y0,z0,x1,y1,z1 (default: every particle's whole support)")
    sph.add_argument("--kernel", default="cubic", choices=sorted(KERNEL_NAMES))
    sph.add_argument("--fields", default="density", help="comma-separated fields (default: density)")
    sph.add_argument("--normalize", action="store_true", help="Shepard-normalise the fields other than density")
    sph.add_argument("--min-weight", type=float, default=0.05, help="Shepard weight below which a voxel is empty")
    sph.add_argument("--backend", default="gpu", choices=("gpu", "cpu"))
    sph.add_argument("--part-type", type=int, default=0, help="HDF5 snapshots: the PartType group (default 0, gas)")
    sph.add_argument("--smoothing", default="knn", choices=("knn", "eta"), help="how to estimate missing h")
    sph.add_argument("--neighbours", type=int, default=32, help="neighbours for estimated h (default 32)")
    sph.add_argument(
        "--quality",
        default="default",
        choices=list(QUALITY_PRESETS),
        help="deposit preset: " + "; ".join(f"{k}: {_literal(text)}" for k, (_, text, _) in QUALITY_PRESETS.items()),
    )
    sph.add_argument(
        "--level-h",
        type=float,
        default=None,
        help="h in voxels above which particles deposit on coarser grids "
        f"(0: never; default {DepositSettings.level_h:g}, or the --quality preset's)",
    )
    sph.add_argument(
        "--box-h",
        type=float,
        default=None,
        help="h in voxels below which a particle deposits its kernel's (separable) cell integrals "
        f"(0: never, sub-points instead; at most {MAX_BOX_H:g}; default {DepositSettings.box_h:g})",
    )
    sph.add_argument(
        "--subsamples",
        type=int,
        default=None,
        help="most sub-points per axis for particles below a voxel when --box-h 0",
    )
    _add_json(sph)
    sph.set_defaults(func=cmd_resample_sph)

    fe = sub.add_parser("resample-fe", help="scan-convert a finite-element mesh to an OpenVDB volume (GPU or CPU)")
    fe.add_argument(
        "input",
        type=Path,
        help="a volume mesh: Exodus II (.exo, .e) or what meshio reads (.vtu, .vtk, .msh, .inp, .xdmf, .bdf, ...)",
    )
    fe.add_argument("--out", required=True, help="the .vdb file to write (one grid per field)")
    fe.add_argument("--blend", default=None, help="also save a render-ready scene with the volume here")
    _add_look(fe)
    fe.add_argument("--format", default=None, help="meshio file format (default: from the extension)")
    fe_size = fe.add_mutually_exclusive_group()
    fe_size.add_argument(
        "--resolution", type=int, default=None, help=f"voxels along the longest side (default {defaults.RESOLUTION})"
    )
    fe_size.add_argument("--voxel-size", type=float, nargs="+", default=None, metavar="S", help="voxel size (1 or 3)")
    fe.add_argument("--bounds", default=None, help="x0,y0,z0,x1,y1,z1: convert only this box (default: the mesh's)")
    fe.add_argument("--fields", default=None, help="comma-separated point/cell data (default: the first)")
    fe.add_argument("--backend", default="gpu", choices=("gpu", "cpu"))
    fe.add_argument(
        "--time-step", type=int, default=None, metavar="K", help="XDMF/Exodus time series: step K, from 0 (default 0)"
    )
    _add_json(fe)
    fe.set_defaults(func=cmd_resample_fe)

    bake = sub.add_parser("bake", help="bake a time series (grids, particles, meshes) to a numbered VDB sequence")
    bake.add_argument(
        "series",
        help="one file of a numbered series, a pattern (name_####.ext, name_*.ext), a .pvd, or one 4D grid file "
        "(its time steps)",
    )
    bake.add_argument("--out", required=True, help="the folder for NAME_0001.vdb ... and bake.json")
    bake.add_argument("--kind", default=None, choices=("grid", "particles", "mesh"), help="default: from the extension")
    bake.add_argument("--name", default=None, help="file name stem (default: the series' own)")
    bake.add_argument("--fields", default=None, help="comma-separated fields (default: all grids; density; the first)")
    bake_size = bake.add_mutually_exclusive_group()
    bake_size.add_argument(
        "--resolution", type=int, default=None, help="particles/meshes: voxels along the longest side"
    )
    bake_size.add_argument(
        "--voxel-size",
        type=float,
        nargs="+",
        default=None,
        metavar="S",
        help="grids: override the files' voxel size (metres; one value or three); particles/meshes: the voxel",
    )
    bake.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="grids: override the world position of voxel (0, 0, 0), as import-grid's",
    )
    bake.add_argument("--bounds", default=None, help="particles/meshes: x0,y0,z0,x1,y1,z1 for every step")
    bake.add_argument("--backend", default="gpu", choices=("gpu", "cpu"))
    bake.add_argument("--frame-start", type=int, default=1, help="the frame that shows the first step")
    bake.add_argument(
        "--workers", type=int, default=None, help="bake on a local Dask cluster of N worker processes, a task per step"
    )
    bake.add_argument("--scheduler", default=None, help="bake on an existing Dask scheduler (tcp://host:port)")
    bake.add_argument(
        "--stride", type=int, default=1, help="frames per step: above 1, frames in between are interpolated linearly"
    )
    bake.add_argument("--blend", default=None, help="also save a render-ready scene with the Volume sequence here")
    _add_look(bake)
    bake.add_argument("--preset", default=defaults.PRESET, choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    _add_json(bake)
    bake.set_defaults(func=cmd_bake)

    study = sub.add_parser(
        "study", help="measure error against time for every quality knob (CSV, plots, markdown summary)"
    )
    study.add_argument(
        "--only", default=None, help="comma-separated sweeps: preview, texture, lighting, sph, fe, cycles, mitsuba"
    )
    study.add_argument("--out", default="out/study", help="folder for the CSVs, plots, study.md and study.json")
    study.add_argument("--quick", action="store_true", help="small inputs and few points (under 2 minutes)")
    _add_json(study)
    study.set_defaults(func=cmd_study)

    demo = sub.add_parser("demo", help="the end-to-end slice: import, preview, Cycles, Mitsuba, report")
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--grid-size", type=int, default=64)
    demo.add_argument("--resolution", type=int, default=256)
    demo.add_argument("--samples", type=int, default=64)
    _add_json(demo)
    demo.set_defaults(func=cmd_demo)
    return parser


def _normalise(args) -> None:
    if getattr(args, "voxel_size", None) is not None:
        if len(args.voxel_size) not in (1, 3):
            raise VolVizError("--voxel-size takes one value or three", element="command line")
        args.voxel_size = args.voxel_size[0] if len(args.voxel_size) == 1 else tuple(args.voxel_size)


def _time_text(grid: dict) -> str:
    """A 4D file's step, and that there are more (--time-step K reads another)."""
    steps = grid.get("time_steps", 1)
    if steps <= 1:
        return ""
    return f" time step {grid['time_step']} of {steps} (0..{steps - 1}: --time-step K)"


def _placement_text(grid: dict) -> str:
    """How the file's lengths became metres (what was taken where the file states no unit), or
    that they stayed in the file's unit (particles in Mpc: one Blender unit each), for the text
    output."""
    if grid.get("world_unit"):
        return f"in {grid['world_unit']} (one Blender unit each, {grid.get('world_scale', 1.0):g} m)"
    unit = grid.get("placement_note") or grid.get("file_length_unit") or "no unit stated"
    magnified = grid.get("magnification", 1.0)
    larger = f"; placed {magnified:g}x its size, its scale bars divide it out" if magnified != 1.0 else ""
    return f"in metres ({unit}, x{grid.get('world_scale', 1.0):g}{larger})"


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, tuple):
        return list(value)
    raise TypeError(type(value).__name__)


def main(argv) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input or failure)."""
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv))
    except SystemExit as stop:
        return int(stop.code or 0)
    if args.verbose:
        import os

        from ..core.terminal import VERBOSE_ENV

        os.environ[VERBOSE_ENV] = "1"
    try:
        _normalise(args)
        result = args.func(args)
    except VolVizError as err:
        print(f"volviz: error: {err}", file=sys.stderr)
        if args.json:
            print(json.dumps({"command": args.command, "error": str(err)}))
        return 2
    except Exception as err:  # a library's error no reader turned into a VolVizError: still a message, status 2
        import traceback

        where = getattr(args, "input", None) or getattr(args, "scene", None) or getattr(args, "series", None)
        message = (
            f"{where}: unexpected {type(err).__name__}: {err}" if where else f"unexpected {type(err).__name__}: {err}"
        )
        print(f"volviz: error: {message} (a check VolViz lacks; --verbose prints where)", file=sys.stderr)
        if args.verbose:
            traceback.print_exc()
        if args.json:
            print(json.dumps({"command": args.command, "error": message}))
        return 2
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        for grid in result.get("grids", []):
            print(
                f"{grid['name']}: shape {grid['shape']} voxel {grid['voxel_size']} "
                f"range [{grid['min']:.6g}, {grid['max']:.6g}] sum {grid['sum']:.6g} "
                f"active {grid['active_voxels']} "
                f"placed {_placement_text(grid)}{_time_text(grid)}"
            )
        for name, path in result.get("outputs", {}).items():
            print(f"{name}: {path}")
    sys.stdout.flush()
    return 1 if result.get("verdict") in ("FAIL", "INCONCLUSIVE") else 0
