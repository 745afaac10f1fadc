"""``volviz render``: render a scene's frames with Cycles, EEVEE, Mitsuba or the preview."""

from __future__ import annotations

from pathlib import Path

from ...core.errors import VolVizError
from ...core.progress import run_with_progress
from ..options import (
    RENDER_SPP,
    add_image_size,
    add_json,
    add_legend_options,
    add_orbit,
    add_render_preset,
    clip_planes,
    frame_list,
    open_scene,
    set_image_size,
)
from .animate import key_moves


def add_parser(sub) -> None:
    """The subcommand's arguments."""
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
    add_image_size(render)
    add_render_preset(render, "of the frames (--spp and --percentage override it)")
    add_orbit(render)
    render.add_argument(
        "--clip-plane",
        action="append",
        default=None,
        metavar="NX,NY,NZ,D",
        help="cut every VolViz volume by a world plane, keeping n.p + d >= 0 (repeatable; with the scene's own, "
        "up to 6 a volume)",
    )
    add_legend_options(render)
    add_json(render)
    render.set_defaults(func=run)


def _render_on_farm(scene, args, spp: int, frames: list, out: str, denoise: bool):
    """The frames rendered on a Dask cluster (--scheduler, or a local one of --workers), one
    task a frame, from a copy of the scene as this command has set it up (saved beside the
    scene, so its relative paths hold, and removed after)."""
    from ...addon.bridge.dask_bake import open_client
    from ...addon.bridge.render_check import frame_targets
    from ...addon.bridge.render_farm import farm_frames
    from ...addon.bridge.scene_files import save_as

    source = Path(args.scene).resolve()
    copy = source.with_name(f".{source.stem}.volviz-farm.blend")
    save_as(copy, copy=True)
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


def _render_frames_to(scene, args, spp: int, frames: list, out: str, denoise: bool):
    """(image paths, seconds per frame rendered) of ``frames`` rendered to ``out``: here, or on
    a Dask cluster with --scheduler or --workers."""
    from ...addon.bridge.render_check import render_frames

    if args.scheduler or args.workers:
        return _render_on_farm(scene, args, spp, frames, out, denoise)
    steps = render_frames(scene, args.engine, spp, frames, out, args.legend, args.scale_bar, denoise)
    return run_with_progress(steps, f"render {args.engine}")


def _render_movie(scene, args, spp: int, frames: list, denoise: bool):
    """The frames rendered to PNGs in a temporary folder, then encoded as the film --out at
    --fps (default the scene's), refused before the first frame when it cannot be written."""
    import tempfile

    from ...addon.bridge.movie_output import check_movie_output, encode_movie

    render = scene.render
    width = round(render.resolution_x * render.resolution_percentage / 100)
    height = round(render.resolution_y * render.resolution_percentage / 100)
    fps = args.fps if args.fps is not None else render.fps
    check_movie_output(args.out, width, height, fps)
    with tempfile.TemporaryDirectory(prefix="volviz-film-") as tmp:
        images, timings = _render_frames_to(scene, args, spp, frames, str(Path(tmp) / "####.png"), denoise)
        encode_movie(images, args.out, fps)
    return [str(args.out)], timings


def run(args) -> dict:
    from ...addon.bridge.movie_output import is_movie

    scene = open_scene(args.scene)
    if scene.camera is None:
        raise VolVizError("the scene has no camera to render through", path=args.scene, element="camera")
    from ...addon.bridge.scene_files import apply_render_options, cut_scene

    preset = apply_render_options(
        scene, args.render_preset, args.legend_title, args.legend_corner, overwrite=not args.no_overwrite
    )
    set_image_size(scene, args)
    frames = frame_list(args.frames, scene)
    if args.engine == "preview" and args.spp is not None:
        raise VolVizError("the preview engine takes no --spp (it marches rays, one per pixel)", element="--spp")
    spp = args.spp if args.spp is not None else preset.samples if preset else RENDER_SPP
    cut_scene(scene, clip_planes(args.clip_plane))
    if args.orbit is not None:
        key_moves(scene, args)  # over --frames, before they render
    denoise = bool(preset and preset.denoise and args.engine == "cycles")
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
