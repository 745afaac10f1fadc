"""One rule for naming a file's format, shared by the grid and particle readers:
a format named by the user wins; otherwise the longest extension the file name
ends with (``.nii.gz`` before ``.gz``), case-insensitively."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import VolVizError


@dataclass(frozen=True)
class FileFormat:
    name: str
    label: str
    extensions: tuple[str, ...]
    read: object


class FormatRegistry(dict):
    """Formats by name, in registration order; ``what`` names them in errors ("grid")."""

    def __init__(self, what: str):
        super().__init__()
        self.what = what

    def register(self, fmt: FileFormat) -> None:
        self[fmt.name] = fmt

    def extensions(self) -> tuple[str, ...]:
        return tuple(ext for fmt in self.values() for ext in fmt.extensions)

    def for_path(self, path, format_name: str | None = None) -> FileFormat:
        """The format named, or the one whose extension the file has (longest match)."""
        if format_name:
            if format_name not in self:
                raise VolVizError(
                    f"unknown {self.what} format {format_name!r} (known: {', '.join(sorted(self))})", path=path
                )
            return self[format_name]
        name = Path(path).name.lower()
        matches = [(len(ext), fmt) for fmt in self.values() for ext in fmt.extensions if name.endswith(ext)]
        if not matches:
            known = ", ".join(sorted(self.extensions()))
            raise VolVizError(
                f"unsupported {self.what} format (known extensions: {known}; or name one with --format)", path=path
            )
        return max(matches, key=lambda m: m[0])[1]
