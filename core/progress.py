"""A text progress bar for the command line (stderr, so --json stdout stays clean)."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """``with ProgressBar("stage", total) as bar: bar.update(k)``."""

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


def run_steps(steps):
    """Run a step generator (one that yields progress and returns its result) to the end."""
    while True:
        try:
            next(steps)
        except StopIteration as finished:
            return finished.value
