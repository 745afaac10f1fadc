"""What the subcommands of ``volviz`` share: defaults shown in the help, argument groups
(the input and its reader options, the look, the render preset, lighting, legends, image
size, orbit, --json) and the parsing of their values (vectors, frames, clip planes)."""

from __future__ import annotations

import math

from ..core import defaults
from ..core.camera import DEFAULT_FOV_X
from ..core.errors import VolVizError
from ..core.lighting import DEFAULT_SHADOW_RESOLUTION, GRADIENT_METHODS, MAX_LIGHTS
from ..core.sph_kernels import KERNELS
from ..core.transfer_function import PRESET_POINTS, REVERSED, preset_names

PRESETS = preset_names()


PRESET_HELP = (
    f"transfer-function preset: {', '.join(PRESET_POINTS)}; add {REVERSED} for its colours reversed (viridis{REVERSED})"
)


KERNEL_NAMES = tuple(KERNELS)


PREVIEW_SIZE = (512, 512)


RENDER_SPP = defaults.RENDER_SPP


DEFAULT_FOV_DEGREES = round(math.degrees(DEFAULT_FOV_X), 6)


def read_options(args) -> dict:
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


def load_tf(args):
    from ..core.transfer_function import TransferFunction

    return TransferFunction.from_json(args.tf) if getattr(args, "tf", None) else None


def vector(text: str, flag: str) -> tuple:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise VolVizError(f"{flag} takes x,y,z (three comma-separated numbers), got {text!r}", element="command line")
    return values


def open_scene(path):
    from ..addon.bridge.scene_files import open_scene

    return open_scene(path)


def frame_list(text: str | None, scene) -> list:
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


def clip_planes(texts) -> tuple:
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


def set_image_size(scene, args) -> None:
    """--resolution W H and --percentage on the scene's render size."""
    from ..addon.bridge.scene_files import set_render_size

    if args.resolution is not None and min(args.resolution) < 1:
        raise VolVizError(f"--resolution takes W H >= 1, got {args.resolution}", element="--resolution")
    if args.percentage is not None and not 1 <= args.percentage <= 10000:
        raise VolVizError(f"--percentage takes 1..10000, got {args.percentage}", element="--percentage")
    set_render_size(scene, args.resolution, args.percentage)


def literal(text: str) -> str:
    """``text`` for an argparse help string (which formats with %): its percent signs kept."""
    return text.replace("%", "%%")


def add_orbit(parser) -> None:
    parser.add_argument(
        "--orbit",
        type=float,
        default=None,
        metavar="DEGREES",
        help="turn the camera this far about the vertical axis through the volumes' centre over --frames, "
        "keeping its framing (whole turns loop: the last frame stops one step short)",
    )


def add_image_size(parser) -> None:
    parser.add_argument(
        "--resolution", type=int, nargs=2, default=None, metavar=("W", "H"), help="image size (default: the scene's)"
    )
    parser.add_argument("--percentage", type=int, default=None, help="render size in percent (default: the scene's)")


def add_render_preset(parser, whose: str) -> None:
    from ..core.render_choices import RENDER_PRESETS

    parser.add_argument(
        "--render-preset",
        default=None,
        choices=tuple(RENDER_PRESETS),
        help=f"samples, size and denoising {whose}: "
        + "; ".join(f"{k}: {literal(p.description)}" for k, p in RENDER_PRESETS.items())
        + f" (default: {defaults.RENDER_SPP} samples, no denoising, the size as it is)",
    )


def add_look(parser):
    """The options of a saved scene (--blend): its look, the engine it renders with and its preset."""
    from ..core.render_choices import DEFAULT_ENGINE, DEFAULT_LOOK, ENGINE_NAMES, LOOK_NONE, LOOKS

    parser.add_argument(
        "--look",
        default=DEFAULT_LOOK,
        choices=(*LOOKS, LOOK_NONE),
        help=f"the world and key light of the --blend scene (default {DEFAULT_LOOK})",
    )
    parser.add_argument(
        "--render-engine",
        default=DEFAULT_ENGINE,
        choices=ENGINE_NAMES,
        help="the engine F12 and Render Animation use in the --blend scene, set up to show what the preview "
        f"shows (preview: the VolViz engine; default {DEFAULT_ENGINE})",
    )
    add_render_preset(parser, "of the --blend scene")


def blend_scene(args):
    """An empty scene for the objects of a command given --blend (None without it)."""
    if not args.blend:
        return None
    from ..addon.bridge.scene_setup import reset_to_empty_scene

    return reset_to_empty_scene()


def save_scene(scene, args, corners=None) -> None:
    """Frame the camera, apply the look, set the render engine up and save ``args.blend``."""
    from ..addon.bridge.scene_files import save_scene

    save_scene(scene, args.blend, args.look, args.render_engine, args.render_preset, corners=corners)


def add_lighting_options(parser) -> None:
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


def add_legend_options(parser) -> None:
    from ..core.legend import CORNERS

    parser.add_argument(
        "--legend", action="store_true", help="lay the TF's colour bar (ticks, name, units) over the image"
    )
    parser.add_argument("--scale-bar", action="store_true", help="lay a scale bar in world units over the image")
    parser.add_argument("--legend-title", default="", help="the colour bar's title (default: the field and its units)")
    parser.add_argument(
        "--legend-corner", default=None, choices=CORNERS, help="where the colour bar goes (default top_right)"
    )


def add_json(parser):
    parser.add_argument("--json", action="store_true", help="print one JSON object as the last stdout line")


def add_input(parser):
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
