"""The last quality study run on this machine, as the panel's presets read it.

``volviz study`` copies its ``study.json`` into the extension's user folder
(``quality_presets.STUDY_RECORD``); the panel draws often, so the file is read
again only when it changes.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..cli.quality_study import study_record_path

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
