"""``volviz render``: render a scene's frames with Cycles, EEVEE, Mitsuba or the preview."""

from __future__ import annotations

from ...core.errors import VolVizError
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


def run(args) -> dict:
    from ...api.rendering import render_scene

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
    outputs, timings = render_scene(
        scene,
        args.engine,
        spp,
        frames,
        args.out,
        legend=args.legend,
        scale_bar=args.scale_bar,
        denoise=denoise,
        fps=args.fps,
        scheduler=args.scheduler,
        workers=args.workers,
        blend=args.scene,
    )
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
