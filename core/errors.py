"""The exceptions VolViz raises for bad input or a failed step: ``VolVizError`` and the
subclasses a script can catch by kind (``ReadError``, ``MemoryLimit``, ``OptionError``,
``SessionError``). Each message is the one the command line prints after ``volviz: error:``."""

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

    def as_kind(self, kind: type[VolVizError]) -> VolVizError:
        """This error as ``kind`` (its message unchanged), where it is a plain VolVizError;
        an error that already says its kind keeps it."""
        if type(self) is not VolVizError:
            return self
        made = kind(self.reason, path=self.path, element=self.element)
        made.__cause__ = self.__cause__
        return made


class ReadError(VolVizError):
    """A file could not be read: missing, damaged, cut short, a header that lies, a format or
    an option its reader does not take."""


class MemoryLimit(VolVizError):
    """Work refused before allocating past the memory that can be had (``core.memory_budget``)."""


class OptionError(VolVizError):
    """An option's value refused (an argument of the command line or of the library's verbs)."""


class SessionError(VolVizError):
    """The Blender session behind the library's GPU and render verbs could not start, or an
    object of the session (a Scene) was used after it was replaced."""


@contextmanager
def errors_of_kind(kind: type[VolVizError]):
    """Inside it, a plain VolVizError leaves as ``kind`` (``ReadError`` around a reader):
    the message is the same, a script can catch it by kind."""
    try:
        yield
    except VolVizError as err:
        if type(err) is not VolVizError:
            raise
        raise err.as_kind(kind) from err.__cause__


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
    except VolVizError as err:
        if type(err) is not VolVizError:
            raise
        raise err.as_kind(ReadError) from err.__cause__
    except PROGRAMMING_ERRORS:
        raise
    except MemoryError:
        raise MemoryLimit(
            "reading it needs more memory than is free (its header may claim more data than the file holds)",
            path=path,
            element=what,
        ) from None
    except Exception as err:
        reason = str(err).strip() or "no reason given"
        if len(reason) > 200:
            reason = reason[:200] + "..."
        raise ReadError(f"damaged or not readable ({type(err).__name__}: {reason})", path=path, element=what) from err
