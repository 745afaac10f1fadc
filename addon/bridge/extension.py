"""The extension's own package (``bl_ext.<repository>.volviz`` once installed) and its folder:
what ``bpy.utils.extension_path_user``, the preferences and a Dask worker's import ask for."""

from pathlib import Path

PACKAGE = __package__.rsplit(".", 2)[0]  # this module sits in <package>.addon.bridge
PACKAGE_DIR = str(Path(__file__).resolve().parents[2])
