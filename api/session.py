"""The one Blender session behind the library's GPU and render verbs.

``import volviz`` imports no bpy. The first verb that needs Blender (a preview, a resample on
the GPU, a scene, a render, a check) starts it once for the process, as the command line
does: the extension zip built from this tree, installed into an isolated Blender user folder
(``build/blender-home``, or ``$VOLVIZ_BLENDER_HOME``) and enabled, so the code that runs is
the installed ``bl_ext.user_default.volviz`` a user's Blender runs. Inside Blender (the
extension already enabled) that package is used as it is.

The installed package is a second copy of this code in the process. ``call`` runs one of its
functions: VolViz values (Volume, TransferFunction, Camera, ...: frozen dataclasses) cross
into that copy's classes and back, its errors leave as this copy's (``except
volviz.ReadError`` catches them), and its long work moves a notebook progress bar."""

from __future__ import annotations

import dataclasses
import importlib
import os
import sys
from pathlib import Path

from ..core.errors import SessionError

ROOT = Path(__file__).resolve().parents[1]
INSTALLED = "bl_ext.user_default.volviz"
OWN = __package__.rsplit(".", 1)[0]  # "volviz" from a source tree or a pip install, else INSTALLED

_installed = None


def installed():
    """The installed extension's package; the first call starts Blender (a few seconds)."""
    global _installed
    if _installed is None:
        _installed = _start()
    return _installed


def _start():
    if OWN.startswith("bl_ext."):
        return sys.modules[OWN]  # this copy is the installed extension (Blender, the command line)
    if "bpy" in sys.modules and INSTALLED in sys.modules:
        return sys.modules[INSTALLED]  # inside a Blender with the extension enabled
    scripts = ROOT / "scripts"
    if not (scripts / "build_extension.py").is_file():
        raise SessionError(f"the extension's builder is missing from {scripts} (a damaged install)")
    sys.path.insert(0, str(scripts))
    try:
        import blender_session
        import build_extension
    finally:
        sys.path.remove(str(scripts))
    from ..core.terminal import captured_output

    home = Path(os.environ.get("VOLVIZ_BLENDER_HOME", ROOT / "build" / "blender-home"))
    try:
        with captured_output():  # Blender's set-up lines, shown only if it fails
            return blender_session.open_session(home, build_extension.build())
    except RuntimeError as err:  # bpy imported before the isolated user folder was set
        raise SessionError(f"Blender could not start for VolViz: {err}") from None


def _twin_name(module: str, source: str, target: str) -> str | None:
    if module == source or module.startswith(source + "."):
        return target + module[len(source) :]
    return None


def convert(value, source: str, target: str):
    """``value`` with every VolViz dataclass of package ``source`` made again as its twin
    in package ``target`` (field by field), through tuples, lists and dicts."""
    if source == target:
        return value
    if isinstance(value, (list, tuple)):
        made = [convert(v, source, target) for v in value]
        return type(value)(made) if not hasattr(value, "_fields") else type(value)(*made)
    if isinstance(value, dict):
        return {k: convert(v, source, target) for k, v in value.items()}
    cls = type(value)
    twin_module = _twin_name(cls.__module__, source, target)
    if twin_module is None:
        return value
    twin = getattr(importlib.import_module(twin_module), cls.__qualname__)
    if dataclasses.is_dataclass(value):
        fields = {f.name: convert(getattr(value, f.name), source, target) for f in dataclasses.fields(value) if f.init}
        return twin(**fields)
    if hasattr(value, "reason"):  # a VolVizError of either copy
        return twin(value.reason, path=value.path, element=value.element)
    return value


def call(module: str, function: str, *args, **kwargs):
    """``function`` of ``module`` (relative to the package: ``"api.preview"``) run in the
    session's copy, on and to this copy's values, its errors raised as this copy's."""
    package = installed()
    target = package.__name__
    fn = getattr(importlib.import_module(f"{target}.{module}"), function)
    progress = importlib.import_module(f"{target}.api.notebook_progress")
    try:
        with progress.notebook_bars():
            result = fn(*convert(args, OWN, target), **convert(kwargs, OWN, target))
    except Exception as err:
        if target == OWN or not type(err).__module__.startswith(target):
            raise
        raise convert(err, target, OWN) from None
    return convert(result, target, OWN)
