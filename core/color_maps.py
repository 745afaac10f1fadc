"""Colour maps: matplotlib's perceptual and diverging maps, as tables VolViz ships.

``data/color_maps.json`` is written from matplotlib by ``scripts/make_color_maps.py``
(never typed in) and checked against it entry by entry in the tests. Entries are
sRGB display colours; ``color_points`` linearises them once, for a transfer
function. A name ending in ``_r`` is the map reversed.
"""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path

import numpy as np

from .color_space import srgb_to_linear
from .errors import VolVizError

TABLES = Path(__file__).resolve().parent / "data" / "color_maps.json"
REVERSED = "_r"


@cache
def _maps() -> dict:
    return json.loads(TABLES.read_text())["maps"]


def names() -> tuple[str, ...]:
    """The maps VolViz ships (each also reversed, ``<name>_r``)."""
    return tuple(_maps())


def split_reversed(name: str) -> tuple[str, bool]:
    """(base map, reversed?) of a map name; an unknown name is an error naming the known ones."""
    reverse = name.endswith(REVERSED) and name[: -len(REVERSED)] in _maps()
    base = name[: -len(REVERSED)] if reverse else name
    if base not in _maps():
        raise VolVizError(
            f"unknown colour map {name!r} (known: {', '.join(names())}, each also with {REVERSED})",
            element="colour map",
        )
    return base, reverse


def srgb_table(name: str) -> np.ndarray:
    """(256, 3) display (sRGB) colours of a map, entry i at u = i / 255."""
    base, reverse = split_reversed(name)
    table = np.asarray(_maps()[base]["srgb"], dtype=np.float64)
    return table[::-1].copy() if reverse else table


def color_points(name: str) -> tuple[tuple[float, tuple[float, float, float]], ...]:
    """A transfer function's colour points (scene-linear) for a map: one per entry."""
    table = srgb_to_linear(srgb_table(name))
    u = np.linspace(0.0, 1.0, len(table))
    return tuple((float(a), tuple(float(c) for c in rgb)) for a, rgb in zip(u, table, strict=True))
