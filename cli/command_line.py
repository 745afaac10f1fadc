"""The ``volviz`` command line.

Registered with ``bpy.utils.register_cli_command`` (so ``blender -c volviz ...``
works in a full Blender) and called by the repository's ``./volviz`` script
inside the bpy module. Every subcommand takes ``--json`` and then prints one
JSON object as its last stdout line.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
from pathlib import Path

import numpy as np

from ..core.errors import VolVizError
from . import commands
from .commands import SUBCOMMANDS


def build_parser() -> argparse.ArgumentParser:
    from ..api import version

    parser = argparse.ArgumentParser(prog="volviz", description="VolViz: scientific volumes in Blender")
    parser.add_argument("--version", action="version", version=f"volviz {version()}")
    parser.add_argument(
        "--verbose", action="store_true", help="show Blender's set-up and the GPU driver's messages (EGL, Mesa)"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name in SUBCOMMANDS:
        importlib.import_module(f"{commands.__name__}.{name}").add_parser(sub)
    return parser


def needs_blender(args) -> bool:
    """Whether a parsed command needs the Blender session: not ``tf``, nor ``info`` and
    ``probe`` on a file VolViz reads itself (every format but OpenVDB's)."""
    if args.command == "tf":
        return False
    if args.command in ("info", "probe"):
        from ..core.vdb_placement import is_vdb

        return is_vdb(args.input, args.format)
    return True


# A point or vector that starts with a minus sign ("-0.8,0,0.2"): argparse would take it for
# an option (it takes only plain negative numbers for values).
NEGATIVE_LIST = re.compile(r"^-[0-9.][0-9.eE+-]*(,[-+]?[0-9.][0-9.eE+-]*)+$")


def protect_negative_lists(argv) -> list:
    """``argv`` with each such value led by a space, which argparse reads as a value and the
    number parsers strip (``--at -1,2,3`` and ``--seed-line -0.8,0,0 0.8,0,0`` as written)."""
    return [f" {arg}" if NEGATIVE_LIST.match(arg) else arg for arg in argv]


def parse(argv):
    """(the parsed arguments, None) or (None, the exit status) where parsing ended the command
    (``--help``, ``--version``, an argument error: argparse has printed why)."""
    try:
        return build_parser().parse_args(protect_negative_lists(argv)), None
    except SystemExit as stop:
        return None, int(stop.code or 0)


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
    args, status = parse(argv)
    if args is None:
        return status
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
        what = f"unexpected {type(err).__name__}: {err}"
        cause = err.__cause__ or err.__context__  # e.g. what raised inside Dr.Jit's loop
        if cause is not None and str(cause) not in str(err):
            what += f" (from {type(cause).__name__}: {cause})"
        message = f"{where}: {what}" if where else what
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
