"""The library's progress bars: the steps the command line's bar and Blender's progress
count, drawn by tqdm (a widget in Jupyter, text in a terminal) while a verb runs."""

from __future__ import annotations

from contextlib import contextmanager

from ..core.progress import bars_drawn_by


class TqdmBar:
    """``core.progress.ProgressBar``'s interface over ``tqdm.auto.tqdm``."""

    def __init__(self, label: str, total: int):
        from tqdm.auto import tqdm

        self._bar = tqdm(total=max(1, int(total)), desc=label, unit="step", leave=False)

    @property
    def total(self) -> int:
        return self._bar.total

    @total.setter
    def total(self, value: int) -> None:
        self._bar.total = value

    def update(self, done: int) -> None:
        self._bar.n = min(int(done), self._bar.total)
        self._bar.refresh()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._bar.close()
        return False


@contextmanager
def notebook_bars():
    """Inside it, long work draws tqdm bars (where tqdm is installed; else the terminal's)."""
    try:
        import tqdm  # noqa: F401
    except ImportError:
        yield
        return
    with bars_drawn_by(TqdmBar):
        yield
