"""Names taken from files (a field named after its file, an object, an output file): always
valid text. A file name that is not valid UTF-8 reaches Python with surrogate escapes
(``os.fsdecode``); Blender's names and OpenVDB's strings refuse those, so each undecodable
byte becomes U+FFFD in the name (the file itself is still opened by its own name)."""

from __future__ import annotations


def text_name(name: str) -> str:
    """``name`` with every undecodable byte (a surrogate escape) replaced by U+FFFD."""
    return name.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
