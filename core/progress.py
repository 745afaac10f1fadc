"""Step generators and how they are run.

Long work (a resample, a bake, a reference check) is a generator that yields its
progress, ``(done, total)`` or ``(stage, done, total)``, between units of work and
returns its result: the modal operators advance it one step per timer tick (a
progress bar, Esc cancels), everything else runs it to the end with ``run_steps``,
the command line with a bar on stderr (``run_with_progress``).
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from contextvars import ContextVar


class ProgressBar:
    """``with ProgressBar("stage", total) as bar: bar.update(k)``; on stderr, so --json stdout stays clean."""

    def __init__(self, label: str, total: int, stream=None, width: int = 30):
        self.label, self.total, self.width = label, max(1, int(total)), width
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()

    def update(self, done: int) -> None:
        frac = min(1.0, done / self.total)
        filled = int(round(frac * self.width))
        elapsed = time.perf_counter() - self.start
        self.stream.write(
            f"\r{self.label:<24} [{'#' * filled}{'.' * (self.width - filled)}] {done}/{self.total} {elapsed:6.1f}s"
        )
        self.stream.flush()

    def __enter__(self):
        self.update(0)
        return self

    def __exit__(self, *exc):
        self.stream.write("\n")
        self.stream.flush()
        return False


# What draws the bars of ``run_with_progress``: the terminal's by default, a notebook's
# (tqdm) while the library's verbs run (``api.notebook_progress``).
_BAR = ContextVar("volviz_progress_bar", default=ProgressBar)


@contextmanager
def bars_drawn_by(factory):
    """Inside it, ``run_with_progress`` draws its bars with ``factory(label, total)`` (an object
    with ``total``, ``update(done)``, ``__enter__`` and ``__exit__``, as ``ProgressBar``)."""
    token = _BAR.set(factory)
    try:
        yield
    finally:
        _BAR.reset(token)


def run_steps(steps, on_step=None):
    """Run a step generator to its end and return its result; ``on_step(*progress)``
    is called with what each step yields."""
    while True:
        try:
            progress = next(steps)
        except StopIteration as finished:
            return finished.value
        if on_step is not None:
            on_step(*progress)


def run_with_progress(steps, label: str, show: bool = True, stage: str | None = None, by_stage: bool = False):
    """Run a step generator with a command-line progress bar (its last two values,
    done and total); with ``stage``, only that stage's steps move the bar; ``by_stage``: a
    bar for each stage in turn, labelled with it. Its result."""
    bar, last, shown = None, [None], [None]

    def update(*progress):
        nonlocal bar
        if stage is not None and progress[0] != stage:
            return
        done, total = progress[-2:]
        if by_stage and bar is not None and progress[0] != shown[0]:
            bar.update(bar.total)
            bar.__exit__(None, None, None)
            bar = None
        if bar is None:
            shown[0] = progress[0]
            bar = _BAR.get()(f"{label}: {progress[0]}" if by_stage else label, total).__enter__()
        bar.total = max(1, int(total))  # work that plans as it goes (a check adding runs) moves its total
        bar.update(done)
        last[0] = done

    try:
        try:
            result = run_steps(steps, update if show else None)
        except BaseException:
            steps.close()  # an interrupt (Ctrl-C, a notebook's stop): the work's own clean-up runs now
            raise
        if bar is not None and last[0] != bar.total:
            bar.update(bar.total)  # the last step's count was the work started, not done
        return result
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)


def staged(steps, stage: str):
    """A generator of (done, total) steps as one of (stage, done, total) steps, with the
    same result (for ``yield from`` in a pipeline of stages, and the modal operators)."""
    while True:
        try:
            done, total = next(steps)
        except StopIteration as finished:
            return finished.value
        yield stage, done, total
