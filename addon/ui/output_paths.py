"""Where an import from the UI writes its files: never beside the source (a DICOM
series folder, a package's data folder) unless asked, never over a file silently.

The default folder is ``//volviz/`` beside a saved .blend (so the files travel with
the project), else the Preferences' cache folder; in it, a new file's name is the
source's stem, made unique (``brain.vdb``, ``brain_2.vdb``, ...). An OpenVDB source
needs no copy: the object reads it where it is."""

from __future__ import annotations

from pathlib import Path

import bpy

from ...core.names import text_name
from ..bridge.import_series import series_stem
from .preferences import cache_folder

BLEND_FOLDER = "//volviz"


def output_folder() -> Path:
    """``//volviz/`` beside the saved .blend, else the cache folder."""
    if bpy.data.filepath:
        return Path(bpy.path.abspath(BLEND_FOLDER))
    return cache_folder()


def unique_path(folder: Path, stem: str, suffix: str = ".vdb") -> Path:
    """``folder/stem.suffix``, or with _2, _3, ... where that file exists."""
    path = folder / f"{stem}{suffix}"
    number = 2
    while path.exists():
        path = folder / f"{stem}_{number}{suffix}"
        number += 1
    return path


def import_output(source, output: str = "") -> Path:
    """The VDB an import dialog writes: ``output`` as given (a folder: a unique name in it),
    else a unique name in ``output_folder()``."""
    stem = text_name(Path(source).name.split(".")[0]) or "volume"
    if output:
        path = Path(bpy.path.abspath(output))
        return unique_path(path, stem) if output.endswith(("/", "\\")) or path.is_dir() else path
    return unique_path(output_folder(), stem)


def series_output(source, output: str = "") -> Path:
    """The folder a series bake writes (its cache: a second bake resumes there)."""
    if output:
        return Path(bpy.path.abspath(output))
    return output_folder() / f"{text_name(series_stem(source))}_vdb"
