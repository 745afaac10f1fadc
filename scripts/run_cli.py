"""``./volviz ARGS``: build the extension if needed, install it into an
isolated Blender user folder, and run its command line inside bpy."""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import blender_session  # noqa: E402
import build_extension  # noqa: E402


@contextlib.contextmanager
def _quiet(verbose: bool):
    """Blender's install and preference messages go to a log, shown only if the set-up fails
    (``--verbose``: shown as they come)."""
    if verbose:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as log:
        saved = os.dup(1), os.dup(2)
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        except BaseException:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            log.seek(0)
            sys.stderr.write(log.read().decode(errors="replace"))
            raise
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def main() -> int:
    args = sys.argv[1:]
    verbose = "--verbose" in args
    if verbose:
        args.remove("--verbose")
        os.environ["VOLVIZ_VERBOSE"] = "1"  # the GPU start's EGL and Mesa lines too
    with _quiet(verbose):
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
