"""The one exception type VolViz raises for bad input or a failed step."""

from __future__ import annotations

from contextlib import contextmanager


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


# Programming errors, never a file's fault: not turned into a file's error.
PROGRAMMING_ERRORS = (NameError, ImportError)


@contextmanager
def reading(path, what: str):
    """Inside it, any failure of a reading library (numpy, nibabel, pynrrd, tifffile,
    pydicom, h5py, meshio, zipfile, gzip, zlib, tokenize: each has its own exception
    classes for damaged, cut or hostile input) becomes a VolVizError naming the file, ``what``
    was being read (the element) and the library's reason, the original chained for
    ``--verbose``; running out of memory becomes one too (a header claiming more than the file
    holds, caught too late). Programming errors pass through."""
    try:
        yield
    except (VolVizError, *PROGRAMMING_ERRORS):
        raise
    except MemoryError:
        raise VolVizError(
            "reading it needs more memory than is free (its header may claim more data than the file holds)",
            path=path,
            element=what,
        ) from None
    except Exception as err:
        reason = str(err).strip() or "no reason given"
        if len(reason) > 200:
            reason = reason[:200] + "..."
        raise VolVizError(f"damaged or not readable ({type(err).__name__}: {reason})", path=path, element=what) from err
