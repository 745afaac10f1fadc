"""``./volviz ARGS``: build the extension if needed, install it into an
isolated Blender user folder, and run its command line inside bpy."""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blender_session  # noqa: E402
import build_extension  # noqa: E402


def _terminal():
    """``core/terminal.py`` of the source tree (bpy-free, no package imports), loaded before
    bpy: its ``captured_output`` keeps Blender's set-up messages in a log shown on failure."""
    spec = importlib.util.spec_from_file_location("volviz_terminal", HERE.parent / "core" / "terminal.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> int:
    args = sys.argv[1:]
    terminal = _terminal()
    if "--verbose" in args:
        args.remove("--verbose")
        os.environ[terminal.VERBOSE_ENV] = "1"  # the GPU start's EGL and Mesa lines too
    with terminal.captured_output():
        zip_path = build_extension.build()
        home = Path(os.environ.get("VOLVIZ_BLENDER_HOME", HERE.parent / "build" / "blender-home"))
        addon = blender_session.open_session(home, zip_path)
    return addon.cli.command_line.main(args)


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy's atexit teardown prints nanobind leak notices; skip it once output is flushed.
    os._exit(status)
