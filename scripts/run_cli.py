"""``./volviz ARGS``: parse the arguments in the source tree (no Blender: ``--help``,
``--version`` and argument errors answer at once, and ``tf`` and ``info`` on the formats VolViz
reads itself run there); every other command builds the extension if needed, installs it
into an isolated Blender user folder and runs its command line inside bpy."""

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


def _source_command_line():
    """The source tree's ``cli.command_line``, the tree imported as package ``volviz``."""
    if "volviz" not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            "volviz", HERE.parent / "__init__.py", submodule_search_locations=[str(HERE.parent)]
        )
        sys.modules["volviz"] = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(sys.modules["volviz"])
    return importlib.import_module("volviz.cli.command_line")


def main() -> int:
    args = sys.argv[1:]
    terminal = _terminal()
    if "--verbose" in args:
        args.remove("--verbose")
        os.environ[terminal.VERBOSE_ENV] = "1"  # the GPU start's EGL and Mesa lines too
    command_line = _source_command_line()
    parsed, status = command_line.parse(args)
    if parsed is None:
        return status  # --help, --version or an argument error: answered without Blender
    if not command_line.needs_blender(parsed):
        return command_line.main(args)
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
