"""``volviz preview``: render a .vdb with the GPU preview to a PNG or a linear EXR."""

from __future__ import annotations

import json
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from ...core import defaults
from ...core.errors import VolVizError
from ...core.lighting import (
    DEFAULT_SHADOW_RESOLUTION,
    Lights,
    Shading,
    parse_light,
)
from ...core.preview_settings import PREVIEW_MODES
from ...core.texture_precision import PRECISIONS
from ..options import (
    DEFAULT_FOV_DEGREES,
    PRESET_HELP,
    PRESETS,
    PREVIEW_SIZE,
    add_json,
    add_legend_options,
    add_lighting_options,
    clip_planes,
    load_tf,
    vector,
)


def add_parser(sub) -> None:
    """The subcommand's arguments."""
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
        choices=("auto", *PRECISIONS),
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
    add_lighting_options(prev)
    add_legend_options(prev)
    add_json(prev)
    prev.set_defaults(func=run)


CAMERA_VIEW_OPTIONS = {"eye": "--eye", "target": "--target", "up": "--up", "fov": "--fov", "ortho": "--ortho"}


def _camera_file(path):
    """The camera of a JSON file: its "camera" object (a --json report's) or the file's own,
    with camera_to_world and projection (4x4, OpenGL) and width and height in pixels."""
    from ...core.camera import Camera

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
    from ...api.preview import preview_camera

    given = [flag for name, flag in CAMERA_VIEW_OPTIONS.items() if getattr(args, name) is not None]
    if args.camera is not None:
        if given:
            raise VolVizError(f"--camera sets the whole view; {', '.join(given)} would be ignored", element="--camera")
        return _camera_file(args.camera)
    return preview_camera(
        volume,
        args.width,
        args.height,
        eye=vector(args.eye, "--eye") if args.eye else None,
        target=vector(args.target, "--target") if args.target else None,
        up=vector(args.up or "0,0,1", "--up"),
        view=args.view,
        fov=args.fov,
        ortho=args.ortho,
    )


def stereo_path(out, layout: str) -> Path:
    """Where a stereo layout goes beside ``out``: ``frame.png`` -> ``frame_anaglyph.png``."""
    out = Path(out)
    return out if layout == "side_by_side" else out.with_name(f"{out.stem}_{layout}{out.suffix}")


def _stereo_outputs(args, pair):
    """The stereo pair of --stereo SEPARATION: side by side (left eye on the left) at --out,
    a red-cyan anaglyph (red from the left eye, green and blue from the right) beside it."""
    from ...addon.bridge.image_files import save_image
    from ...core import stereo

    left, right = pair
    outputs = {}
    layouts = (("side_by_side", stereo.side_by_side(left, right)), ("anaglyph", stereo.anaglyph(left, right)))
    for layout, image in layouts:
        outputs[layout] = str(save_image(stereo_path(args.out, layout), image))
    outputs["image"] = outputs["side_by_side"]
    return outputs


def _preview_legends(args, volume, tf, camera):
    """The colour bar and scale bar that --legend and --scale-bar ask for
    (``api.preview.preview_legends``), what had no room reported as a note on stderr."""
    from ...api.preview import preview_legends

    legends = preview_legends(volume, tf, camera, args.legend, args.scale_bar, args.legend_title, args.legend_corner)
    for note in legends.notes:
        print(f"note: {note}", file=sys.stderr)
    return legends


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


def _lighting_of(args, camera):
    """(shaded, lit) of the preview's lighting options: a Shading, Lights or None each."""
    lit_only = [f for f, given in (("--light", args.light), ("--world", args.world)) if given]
    if not args.lit and (lit_only or args.anisotropy or args.shadow_resolution != DEFAULT_SHADOW_RESOLUTION):
        raise VolVizError("--light, --world, --anisotropy and --shadow-resolution go with --lit", element="--lit")
    if not args.shading and (args.shade_light or args.no_modulation or args.gradient != "auto"):
        raise VolVizError("--gradient, --no-modulation and --shade-light go with --shading", element="--shading")
    from ...api.preview import check_lighting, key_light

    check_lighting(args.mode, args.shading, args.lit)
    if args.shading:
        direction = vector(args.shade_light, "--shade-light") if args.shade_light else None
        return Shading(
            light_direction=direction, gradient=args.gradient, gradient_modulation=not args.no_modulation
        ), None
    if not args.lit:
        return None, None
    if args.light:
        lights = tuple(parse_light(text) for text in args.light)
    else:
        lights = key_light(camera).lights
    world = vector(args.world, "--world") if args.world else (0.0, 0.0, 0.0)
    return None, Lights(lights, world=world, anisotropy=args.anisotropy, shadow_resolution=args.shadow_resolution)


def run(args) -> dict:
    from ...addon.bridge.image_files import save_image
    from ...api.preview import read_for_preview, render_preview
    from ...core.preview_settings import PreviewSettings
    from ...core.volume_tf import default_transfer_function

    volume = read_for_preview(args.input, args.grid)  # the bar on stderr
    tf = load_tf(args) or default_transfer_function(volume, args.preset)
    camera = _camera_for(volume, args)
    iso = args.iso if args.iso is not None else float(np.mean(tf.value_range))
    shaded, lit = _lighting_of(args, camera)
    settings = PreviewSettings(
        mode=args.mode,
        samples_per_voxel=args.step,
        iso_value=iso,
        isosurfaces=_isosurfaces(args, tf),
        jitter=args.jitter,
        clip_planes=clip_planes(args.clip_plane),
        shaded=shaded,
        lit=lit,
    )
    legends = _preview_legends(args, volume, tf, camera)
    result = render_preview(volume, tf, camera, settings, args.texture, legends, args.stereo)
    if result.stereo is not None:
        outputs = _stereo_outputs(args, result.stereo)
    else:
        outputs = {"image": str(save_image(args.out, result.image))}
    image = result.image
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
            "texture": result.precision,
            "lighting": "shaded" if shaded else "lit" if lit else "none",
            **({"shading": asdict(shaded)} if shaded else {}),
            **({"lights": asdict(lit)} if lit else {}),
        },
        "outputs": outputs,
        "grids": [volume.stats().as_dict()],
        "gpu": result.gpu,
        "level": result.level,
        **({"sparse": result.sparse} if result.sparse else {}),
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
        "timings": result.timings,
    }
