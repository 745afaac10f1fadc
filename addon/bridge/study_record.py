"""The last quality study run on this machine, as the panel's presets read it.

``volviz study`` copies its ``study.json`` into the extension's user folder
(``quality_presets.STUDY_RECORD``); the panel draws often, so the file is read
again only when it changes.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...core.quality_presets import STUDY_RECORD

_cache: dict = {"key": None, "study": None}


def record_path() -> Path | None:
    return study_record_path(create=False)


def last_study() -> dict | None:
    path = record_path()
    try:
        key = (str(path), path.stat().st_mtime_ns) if path is not None else None
    except OSError:
        key = None
    if key != _cache["key"]:
        study = None
        if key is not None:
            try:
                study = json.loads(path.read_text())
            except (OSError, ValueError):
                study = None  # a half-written or foreign file: the presets fall back to estimates
        _cache.update(key=key, study=study)
    return _cache["study"]


def study_record_path(create: bool = False) -> Path | None:
    """Where the panel's quality presets read the last study: the extension's user folder
    (None when not running as an installed extension)."""
    import bpy

    from .extension import PACKAGE

    try:
        return Path(bpy.utils.extension_path_user(PACKAGE, create=create)) / STUDY_RECORD
    except (ValueError, RuntimeError):
        return None


def record_for_presets(study_path: str) -> str | None:
    """Copy ``study.json`` where the panel's quality presets look."""
    target = study_record_path(create=True)
    if target is None:
        return None
    target.write_text(Path(study_path).read_text())
    return str(target)
