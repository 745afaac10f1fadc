"""The ``volviz`` command line.

Registered with ``bpy.utils.register_cli_command`` (so ``blender -c volviz ...``
works in a full Blender) and called by the repository's ``./volviz`` script
inside the bpy module. Every subcommand takes ``--json`` and then prints one
JSON object as its last stdout line.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from ..addon.errors import VolVizError


def _grid_info(path: Path, args) -> list:
    if path.suffix.lower() == ".vdb":
        from .vdb_files import read_vdb

        return read_vdb(path)
    from ..addon.grid_readers import read_grid

    return [read_grid(path, voxel_size=args.voxel_size, origin=args.origin)]


def cmd_info(args) -> dict:
    path = Path(args.file)
    t = time.perf_counter()
    volumes = _grid_info(path, args)
    return {
        "command": "info",
        "inputs": {"file": str(path)},
        "outputs": {},
        "grids": [v.stats().as_dict() for v in volumes],
        "timings": {"read": time.perf_counter() - t},
    }


def cmd_import_grid(args) -> dict:
    import bpy

    from .import_grid import import_grid

    t = time.perf_counter()
    result = import_grid(
        args.input,
        args.out,
        voxel_size=args.voxel_size,
        origin=args.origin,
        field_name=args.field,
        preset=args.preset,
        collection=bpy.context.scene.collection,
    )
    outputs = {"vdb": str(result.vdb_path), "object": result.object_name}
    if args.blend:
        bpy.ops.wm.save_as_mainfile(filepath=str(Path(args.blend).resolve()))
        outputs["blend"] = str(args.blend)
    return {
        "command": "import-grid",
        "inputs": {"file": str(args.input), "voxel_size": args.voxel_size, "origin": args.origin},
        "outputs": outputs,
        "grids": [result.volume.stats().as_dict()],
        "timings": {"import": time.perf_counter() - t},
    }


def _camera_for(volume, args):
    from ..addon.camera import frame_points

    return frame_points(volume.world_corners(), args.width, args.height, direction=args.view)


def cmd_preview(args) -> dict:
    from ..addon.preview_settings import PreviewSettings
    from ..gpu_shaders.gpu_context import init_gpu
    from ..gpu_shaders.raymarch import VolumeResources, render_offscreen
    from .image_files import save_png
    from .import_grid import default_transfer_function
    from .vdb_files import read_vdb

    volume = read_vdb(args.input, args.grid)[0]
    tf = default_transfer_function(volume, args.preset)
    camera = _camera_for(volume, args)
    info = init_gpu()
    settings = PreviewSettings(samples_per_voxel=args.samples_per_voxel)
    t = time.perf_counter()
    resources = VolumeResources.create(volume, tf)
    upload = time.perf_counter() - t
    t = time.perf_counter()
    image = render_offscreen(resources, camera, settings)
    draw = time.perf_counter() - t
    save_png(args.out, image[..., :3])
    return {
        "command": "preview",
        "inputs": {"file": str(args.input), "samples_per_voxel": args.samples_per_voxel},
        "outputs": {"png": str(args.out)},
        "grids": [volume.stats().as_dict()],
        "gpu": info.as_dict(),
        "image": {
            "mean_rgb": [float(v) for v in image[..., :3].mean(axis=(0, 1))],
            "mean_alpha": float(image[..., 3].mean()),
        },
        "timings": {"upload": upload, "render": draw},
    }


def cmd_demo(args) -> dict:
    from .demo import run_demo

    return run_demo(args.out, grid_size=args.grid_size, resolution=args.resolution, samples=args.samples)


def _add_json(parser):
    parser.add_argument("--json", action="store_true", help="print one JSON object as the last stdout line")


def _add_placement(parser):
    parser.add_argument(
        "--voxel-size",
        type=float,
        nargs="+",
        default=[1.0],
        metavar="S",
        help="world size of a voxel: one value, or three for x y z (default 1)",
    )
    parser.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=[0.0, 0.0, 0.0],
        metavar=("X", "Y", "Z"),
        help="world position of voxel (0, 0, 0) (default 0 0 0)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="volviz", description="VolViz: scientific volumes in Blender")
    sub = parser.add_subparsers(dest="command", required=True)

    info = sub.add_parser("info", help="describe the grids of a file")
    info.add_argument("file")
    _add_placement(info)
    _add_json(info)
    info.set_defaults(func=cmd_info)

    imp = sub.add_parser("import-grid", help="import a grid file as an OpenVDB volume")
    imp.add_argument("input")
    imp.add_argument("--out", required=True, help="the .vdb file to write")
    _add_placement(imp)
    imp.add_argument("--field", default=None, help="grid name (default: the file name)")
    imp.add_argument("--preset", default="grey_ramp", choices=("grey_ramp", "cool_to_warm"))
    imp.add_argument("--blend", default=None, help="also save the Blender scene here")
    _add_json(imp)
    imp.set_defaults(func=cmd_import_grid)

    prev = sub.add_parser("preview", help="render a .vdb with the GPU preview to a PNG")
    prev.add_argument("input")
    prev.add_argument("--out", required=True)
    prev.add_argument("--grid", default=None, help="grid name (default: the first float grid)")
    prev.add_argument("--width", type=int, default=512)
    prev.add_argument("--height", type=int, default=512)
    prev.add_argument("--samples-per-voxel", type=float, default=2.0)
    prev.add_argument(
        "--view",
        type=float,
        nargs=3,
        default=[1.0, -1.3, 0.8],
        metavar=("X", "Y", "Z"),
        help="direction from the volume's centre to the camera",
    )
    prev.add_argument("--preset", default="grey_ramp", choices=("grey_ramp", "cool_to_warm"))
    _add_json(prev)
    prev.set_defaults(func=cmd_preview)

    demo = sub.add_parser("demo", help="the end-to-end slice: import, preview, Cycles, Mitsuba, report")
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--grid-size", type=int, default=64)
    demo.add_argument("--resolution", type=int, default=256)
    demo.add_argument("--samples", type=int, default=64)
    _add_json(demo)
    demo.set_defaults(func=cmd_demo)
    return parser


def _normalise(args) -> None:
    if hasattr(args, "voxel_size"):
        if len(args.voxel_size) not in (1, 3):
            raise VolVizError("--voxel-size takes one value or three", element="command line")
        args.voxel_size = args.voxel_size[0] if len(args.voxel_size) == 1 else tuple(args.voxel_size)


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, (Path, tuple)):
        return str(value) if isinstance(value, Path) else list(value)
    raise TypeError(type(value).__name__)


def main(argv) -> int:
    """Entry point; returns the exit status (0 ok, 2 bad input or failure)."""
    parser = build_parser()
    try:
        args = parser.parse_args(list(argv))
    except SystemExit as stop:
        return int(stop.code or 0)
    try:
        _normalise(args)
        result = args.func(args)
    except VolVizError as err:
        print(f"volviz: error: {err}", file=sys.stderr)
        if args.json:
            print(json.dumps({"command": args.command, "error": str(err)}))
        return 2
    if args.json:
        print(json.dumps(result, default=_json_default))
    else:
        for grid in result.get("grids", []):
            print(
                f"{grid['name']}: shape {grid['shape']} voxel {grid['voxel_size']} "
                f"range [{grid['min']:.6g}, {grid['max']:.6g}] sum {grid['sum']:.6g} "
                f"active {grid['active_voxels']}"
            )
        for name, path in result.get("outputs", {}).items():
            print(f"{name}: {path}")
    sys.stdout.flush()
    return 0
