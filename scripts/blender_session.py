"""Run the installed VolViz extension inside the bpy module, isolated.

``open_session(user_home)`` points HOME at an isolated Blender user folder
(before bpy is imported), installs the built zip there with
``bpy.ops.extensions.package_install_files`` (only when the zip changed),
enables it, and returns the installed package ``bl_ext.user_default.volviz``:
the code a user's Blender runs, not the source tree.
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

MODULE = "bl_ext.user_default.volviz"


def _digest(path: Path) -> str:
    """The zip as built: its size and modification time (build_extension rewrites it only when an
    input changed; hashing its tens of MB took 0.15 s of every start)."""
    stat = path.stat()
    return f"{stat.st_size}:{stat.st_mtime_ns}"


def open_session(user_home, zip_path):
    """Import bpy with HOME=user_home, install ``zip_path`` if needed, return the add-on module."""
    user_home = Path(user_home).resolve()
    if "bpy" in sys.modules and os.environ.get("HOME") != str(user_home):
        raise RuntimeError("bpy was imported before the isolated user folder was set")
    user_home.mkdir(parents=True, exist_ok=True)
    os.environ["HOME"] = str(user_home)
    import bpy

    # bpy turns bytecode caching off; without it every start compiles the extension and its
    # bundled wheels again (1.5 s, most of it scipy's). This session's user folder is its own.
    sys.dont_write_bytecode = False

    stamp = user_home / "volviz-installed.sha256"
    digest = _digest(Path(zip_path))
    installed = stamp.is_file() and stamp.read_text() == digest
    if not installed:
        result = bpy.ops.extensions.package_install_files(
            filepath=str(zip_path), repo="user_default", enable_on_install=True, overwrite=True
        )
        if result != {"FINISHED"}:
            raise RuntimeError(f"installing {zip_path} failed: {result}")
        bpy.ops.wm.save_userpref()
        stamp.write_text(digest)
    if MODULE not in bpy.context.preferences.addons:
        bpy.ops.preferences.addon_enable(module=MODULE)
    return importlib.import_module(MODULE)
