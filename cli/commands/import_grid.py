"""``volviz import-grid``: import a grid file as an OpenVDB volume."""

from __future__ import annotations

import time
from pathlib import Path

from ...core import defaults
from ...core.errors import VolVizError
from ..options import PRESET_HELP, PRESETS, add_input, add_json, add_look, load_tf, read_options, save_scene


def add_parser(sub) -> None:
    """The subcommand's arguments."""
    imp = sub.add_parser("import-grid", help="import a grid file as an OpenVDB volume")
    add_input(imp)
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
    add_look(imp)
    add_json(imp)
    imp.set_defaults(func=run)


def run(args) -> dict:

    from ...addon.bridge.import_grid import import_grid
    from ...addon.bridge.scene_setup import reset_to_empty_scene

    t = time.perf_counter()
    scene = reset_to_empty_scene()  # the startup file's cube, light and camera are not the user's
    if args.labels and args.tf:
        raise VolVizError("a label map is coloured per label: --tf would be ignored", element="--labels")
    out = args.out
    if Path(out).is_dir():  # a folder: a unique name in it, as the import dialog's Output does
        from ...addon.ui.output_paths import import_output

        out = import_output(args.input, str(out) + "/")
    result = import_grid(
        args.input,
        out,
        preset=args.preset,
        tf=load_tf(args),
        collection=scene.collection,
        labels=True if args.labels else None,
        **read_options(args),
    )
    outputs = {"vdb": str(result.vdb_path), "objects": result.object_names}
    if args.blend:
        save_scene(scene, args)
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
