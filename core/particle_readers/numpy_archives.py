"""NumPy .npz archives: one array per quantity (no pickles)."""

from __future__ import annotations

import numpy as np

from ..errors import VolVizError
from .columns import particles_from_arrays


def read_npz(path, *, columns=None, notes=None, **_):
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (OSError, ValueError) as err:
        raise VolVizError(f"not a readable .npz archive ({err})", path=path) from None
    return particles_from_arrays(arrays, path=path, mapping=columns, notes=notes)
