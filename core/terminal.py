"""Keeping the user's terminal readable: what C code under VolViz prints (EGL and Mesa
while the GPU starts, Blender's log lines while a file opens or a frame renders) goes
to a temporary log instead, shown only if the work fails; ``VOLVIZ_VERBOSE=1`` (the
command line's ``--verbose``) lets it through as it comes."""

from __future__ import annotations

import io
import os
import sys
import tempfile
from contextlib import contextmanager

VERBOSE_ENV = "VOLVIZ_VERBOSE"


def verbose() -> bool:
    return os.environ.get(VERBOSE_ENV, "0") not in ("", "0")


@contextmanager
def captured_output(streams=(1, 2)):
    """Inside it, writes to these file descriptors (1 stdout, 2 stderr) go to a log, readable
    (from its start) through the yielded file; on an exception the log is written to
    stderr first. Python's own ``sys.stdout`` is flushed on the way in and out."""
    if verbose():
        yield io.StringIO()
        return
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+") as log:
        saved = [os.dup(fd) for fd in streams]
        for fd in streams:
            os.dup2(log.fileno(), fd)
        failed = False
        try:
            yield log
        except BaseException:
            failed = True
            raise
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, copy in zip(streams, saved, strict=True):
                os.dup2(copy, fd)
                os.close(copy)
            log.seek(0)
            if failed:
                sys.stderr.write(log.read())
                log.seek(0)
