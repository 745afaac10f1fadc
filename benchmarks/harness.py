"""What the benchmarks share: the installed add-on in an isolated Blender user folder (in
this process, or a session script in a fresh one whose JSON result is read back), the
``--smoke`` option, the markdown tables they print, and VTK's off-screen window.

Importing this module imports nothing heavy (the peers' processes import it too, and one
of them is timed from its Python start): bpy, VTK and the source tree are imported by the
functions that need them.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# scripts/ (blender_session, build_extension) and tests/ (conftest, fe_meshes) as modules.
for _folder in (ROOT / "tests", ROOT / "scripts", HERE):
    if str(_folder) not in sys.path:
        sys.path.insert(0, str(_folder))

SMOKE_HELP = "a tiny run of seconds that prints the same tables (their numbers mean nothing)"


# --- the add-on ---------------------------------------------------------------------------


def blender_home() -> Path:
    """The benchmarks' Blender user folder: $VOLVIZ_BLENDER_HOME, else build/bench-home
    (never the user's own)."""
    return Path(os.environ.get("VOLVIZ_BLENDER_HOME", ROOT / "build" / "bench-home"))


def source_tree():
    """The source tree as package ``volviz`` (the bpy-free core, as the tests import it:
    tests/conftest.py registers it); returns the package."""
    import conftest  # noqa: F401  (registers ``volviz``)

    return sys.modules["volviz"]


def timed(work, repeats: int):
    """``core.timing.timed``: (minimum wall seconds, median process CPU seconds, last result)
    of ``repeats`` runs after an untimed one; repeats = 0: one timed run alone."""
    source_tree()
    return importlib.import_module("volviz.core.timing").timed(work, repeats)


def open_addon(home=None):
    """The built extension installed into ``home`` (default ``blender_home()``, set as HOME
    before bpy is imported) and enabled in this process, every submodule imported: the
    installed ``bl_ext.user_default.volviz`` a user's Blender runs. The source tree is
    registered as ``volviz`` too (``source_tree``)."""
    import blender_session
    import build_extension

    source_tree()
    addon = blender_session.open_session(Path(home) if home else blender_home(), build_extension.build())
    for info in pkgutil.walk_packages(addon.__path__, addon.__name__ + "."):
        importlib.import_module(info.name)
    return addon


# A session script's first lines: the add-on opened (as ``addon``), its own arguments in ``argv``.
_SESSION_START = """
import sys
sys.path.insert(0, sys.argv[1])
import harness
addon = harness.open_addon(sys.argv[2])
argv = sys.argv[3:]
"""


def run_session(script: str, *args, home=None) -> dict:
    """Run ``script`` (Python source) in a fresh process with the installed add-on opened by
    ``open_addon(home)`` and bound to ``addon``, its arguments (as strings) in ``argv``; the
    JSON object its last stdout line prints. Its stderr is shown when it fails."""
    home = Path(home) if home else blender_home()
    command = [sys.executable, "-c", _SESSION_START + script, str(HERE), str(home), *map(str, args)]
    done = subprocess.run(command, capture_output=True, text=True)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"the Blender session exited {done.returncode}:\n{done.stderr[-4000:]}")
    return json.loads(lines[-1])


def peer_installed(module: str) -> bool:
    """Whether a peer's Python package (vtk, sarracen, mitsuba) is importable here; a
    benchmark leaves the peer's rows out where it is not."""
    return importlib.util.find_spec(module) is not None


# --- options ------------------------------------------------------------------------------


def parse_args(parser: argparse.ArgumentParser, smoke: dict, argv=None) -> argparse.Namespace:
    """``parser``'s arguments with ``--smoke`` added: with it, the options named in ``smoke``
    default to its values (options given on the command line still win)."""
    parser.add_argument("--smoke", action="store_true", help=SMOKE_HELP)
    known, _ = parser.parse_known_args(argv)
    if known.smoke:
        parser.set_defaults(**smoke)
    return parser.parse_args(argv)


# --- markdown tables ----------------------------------------------------------------------


def table_row(cells) -> str:
    """One markdown table row of already formatted cells."""
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def table_header(columns) -> str:
    """A markdown table's header and rule (two lines)."""
    return table_row(columns) + "\n|" + "---|" * len(columns)


def markdown_table(columns, rows) -> str:
    """A markdown table: the header of ``columns``, then one line per row of formatted cells."""
    return "\n".join([table_header(columns), *(table_row(row) for row in rows)])


# --- VTK off screen -----------------------------------------------------------------------


def import_vtk():
    """The ``vtk`` module, its render windows EGL's (headless) unless
    $VTK_DEFAULT_OPENGL_WINDOW names another."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import vtk

    return vtk


def vtk_offscreen(width: int, height: int, background=None):
    """(renderer, window): an off-screen render window of width x height pixels holding one
    renderer (``background`` an RGB triple, else VTK's own)."""
    vtk = import_vtk()
    renderer = vtk.vtkRenderer()
    if background is not None:
        renderer.SetBackground(*background)
    window = vtk.vtkRenderWindow()
    window.SetOffScreenRendering(1)
    window.AddRenderer(renderer)
    window.SetSize(width, height)
    return renderer, window


def vtk_view(renderer, spec: dict) -> None:
    """Point the renderer's camera as ``spec`` says: eye, target, up (world), fov_y_degrees
    (VTK's view angle is vertical) and clip (near, far)."""
    camera = renderer.GetActiveCamera()
    camera.SetPosition(*spec["eye"])
    camera.SetFocalPoint(*spec["target"])
    camera.SetViewUp(*spec["up"])
    camera.SetViewAngle(spec["fov_y_degrees"])
    camera.SetClippingRange(*spec["clip"])


def vtk_rgb(window):
    """The window's back buffer as (height, width, 3) floats in 0..1, top row first."""
    vtk = import_vtk()
    from vtk.util import numpy_support

    grab = vtk.vtkWindowToImageFilter()
    grab.SetInput(window)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    out = grab.GetOutput()
    w, h, _ = out.GetDimensions()
    return numpy_support.vtk_to_numpy(out.GetPointData().GetScalars()).reshape(h, w, 3)[::-1] / 255.0
