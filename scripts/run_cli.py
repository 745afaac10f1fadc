"""``./volviz ARGS``: build the extension if needed, install it into an
isolated Blender user folder, and run its command line inside bpy."""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blender_session  # noqa: E402
import build_extension  # noqa: E402


def main() -> int:
    zip_path = build_extension.build()
    home = Path(os.environ.get("VOLVIZ_BLENDER_HOME", HERE.parent / "build" / "blender-home"))
    addon = blender_session.open_session(home, zip_path)
    return addon.cli.command_line.main(sys.argv[1:])


if __name__ == "__main__":
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    # bpy's atexit teardown prints nanobind leak notices; skip it once output is flushed.
    os._exit(status)
