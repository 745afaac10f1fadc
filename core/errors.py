"""The one exception type VolViz raises for bad input or a failed step."""

from __future__ import annotations


class VolVizError(Exception):
    """A domain error that names the file, the element and the reason.

    Operators turn it into ``self.report({'ERROR'}, str(err))`` and cancel;
    the command line prints it and exits with status 2.
    """

    def __init__(self, reason: str, *, path: str | None = None, element: str | None = None):
        self.reason = reason
        self.path = None if path is None else str(path)
        self.element = element
        super().__init__(str(self))

    def __str__(self) -> str:
        parts = [p for p in (self.path, self.element) if p]
        return ": ".join(parts + [self.reason])
