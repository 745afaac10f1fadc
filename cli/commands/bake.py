"""``volviz bake``: bake a time series (grids, particles, meshes) to a numbered VDB sequence."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ...core import defaults
from ..options import PRESET_HELP, PRESETS, add_json, add_look, save_scene


def add_parser(sub) -> None:
    """The subcommand's arguments."""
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
    bake.add_argument("--backend", default=defaults.BACKEND, choices=defaults.BACKENDS)
    bake.add_argument("--frame-start", type=int, default=1, help="the frame that shows the first step")
    bake.add_argument(
        "--workers", type=int, default=None, help="bake on a local Dask cluster of N worker processes, a task per step"
    )
    bake.add_argument("--scheduler", default=None, help="bake on an existing Dask scheduler (tcp://host:port)")
    bake.add_argument(
        "--stride", type=int, default=1, help="frames per step: above 1, frames in between are interpolated linearly"
    )
    bake.add_argument("--blend", default=None, help="also save a render-ready scene with the Volume sequence here")
    add_look(bake)
    bake.add_argument("--preset", default=defaults.PRESET, choices=PRESETS, metavar="PRESET", help=PRESET_HELP)
    add_json(bake)
    bake.set_defaults(func=run)


def run(args) -> dict:
    from ...addon.bridge.import_series import make_volume_sequences
    from ...api.baking import bake
    from ...core.sph_grid import parse_bounds

    result = bake(
        args.series,
        args.out,
        kind=args.kind,
        name=args.name,
        fields=[f.strip() for f in args.fields.split(",") if f.strip()] if args.fields else None,
        resolution=args.resolution,
        voxel_size=args.voxel_size,
        bounds=parse_bounds(args.bounds) if args.bounds else None,
        origin=args.origin,
        backend=args.backend,
        stride=args.stride,
        scheduler=args.scheduler,
        workers=args.workers,
    )
    outputs = {"folder": str(Path(args.out)), "first": str(result.files[0])}
    if args.blend:
        from ...addon.bridge.scene_files import set_frame_range
        from ...addon.bridge.scene_setup import reset_to_empty_scene

        scene = reset_to_empty_scene()
        objects = make_volume_sequences(scene.collection, result, frame_start=args.frame_start, preset=args.preset)
        set_frame_range(scene, args.frame_start, args.frame_start + len(result.files) - 1)
        save_scene(scene, args, corners=np.concatenate(result.corners))  # framing every step's box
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
