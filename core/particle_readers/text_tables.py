"""CSV / TSV / whitespace tables with a header row (numpy.loadtxt)."""

from __future__ import annotations

import csv
import re
import warnings

import numpy as np

from ..errors import VolVizError
from .columns import particles_from_arrays


def _not_a_number(err: ValueError, names: list[str], path) -> VolVizError:
    """numpy's refusal of a value as a VolVizError naming the column and the file's line (numpy
    counts rows from 0 after the header and columns from 1)."""
    found = re.search(r"string (.*) to float64 at row (\d+), column (\d+)", str(err))
    if found is None:
        return VolVizError(f"not a numeric table ({err})", path=path, element="rows")
    value, row, column = found.group(1), int(found.group(2)), int(found.group(3))
    name = names[column - 1] if 0 < column <= len(names) else f"number {column}"
    return VolVizError(
        f"not a numeric table: column {name!r} on line {row + 2} holds {value}, not a real number",
        path=path,
        element=f"column {name!r}",
    )


def read_table(path, *, columns=None, notes=None, **_):
    try:
        with open(path, newline="") as handle:
            header = handle.readline()
            sample = header + handle.read(4096)
    except OSError as err:
        raise VolVizError(f"cannot read ({err.strerror})", path=path) from None
    if not header.strip():
        raise VolVizError("empty file (expected a header row)", path=path, element="header")
    try:
        delimiter = csv.Sniffer().sniff(sample, delimiters=",\t;").delimiter
    except csv.Error:
        delimiter = None  # whitespace
    names = [
        n.strip().strip('"').lstrip("#").strip() for n in (header.split(delimiter) if delimiter else header.split())
    ]
    if len(set(names)) != len(names) or not all(names):
        raise VolVizError(f"header {header.strip()!r} has empty or repeated column names", path=path, element="header")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "input contained no data": reported below
            data = np.loadtxt(path, delimiter=delimiter, skiprows=1, ndmin=2, dtype=np.float64)
    except ValueError as err:
        raise _not_a_number(err, names, path) from None
    if data.shape[0] == 0:
        raise VolVizError("the file holds no particles", path=path, element="rows")
    if data.shape[1] != len(names):
        raise VolVizError(f"{data.shape[1]} values per row but {len(names)} column names", path=path, element="header")
    arrays = {name: data[:, i] for i, name in enumerate(names)}
    return particles_from_arrays(arrays, path=path, mapping=columns, notes=notes)
