"""HDF5 particle files through h5py.

* SWIFT / Gadget / AREPO layouts (a ``PartType<N>`` group, detected by
  itself): ``Coordinates``, ``Masses`` (or the header's ``MassTable``),
  ``SmoothingLength(s)``, ``Density``/``Densities``, ``InternalEnergy``,
  ``Velocities`` and every other per-particle dataset of the group as a
  field; units from SWIFT's "Expression for physical CGS units" attribute.
* Any other layout: the datasets of ``group`` (default the root), named by
  ``--columns`` where they do not use the common names.
"""

from __future__ import annotations

import h5py
import numpy as np

from ..errors import VolVizError
from .columns import SYNONYMS, find_column, particles_from_arrays

UNIT_ATTRIBUTES = ("Expression for physical CGS units", "units", "Units", "unit")


def _unit(dataset) -> str:
    for key in UNIT_ATTRIBUTES:
        if key in dataset.attrs:
            value = dataset.attrs[key]
            return value.decode() if isinstance(value, bytes) else str(value)
    return ""


def read_hdf5(path, *, columns=None, part_type: int = 0, group: str | None = None, notes=None, **_):
    try:
        handle = h5py.File(path, "r")
    except OSError as err:
        raise VolVizError(f"not a readable HDF5 file ({err})", path=path) from None
    with handle:
        name = group or (f"PartType{part_type}" if f"PartType{part_type}" in handle else "/")
        if name not in handle:
            types = [k for k in handle if k.startswith("PartType")]
            raise VolVizError(f"no group {name!r} (particle groups: {', '.join(types) or 'none'})", path=path)
        source = handle[name]
        mapping = dict(columns or {})
        wanted = {v for v in mapping.values()}
        arrays, units = {}, {}
        for key in wanted:
            target = handle[key] if key.startswith("/") else source.get(key)
            if not isinstance(target, h5py.Dataset):
                raise VolVizError(f"no dataset {key!r}", path=path, element="columns")
            arrays[key] = target[()]
            units[key] = _unit(target)
        for key, dataset in source.items():
            if isinstance(dataset, h5py.Dataset) and dataset.ndim in (1, 2) and key not in arrays:
                arrays[key] = dataset[()]
                units[key] = _unit(dataset)
        if not arrays:
            raise VolVizError(f"group {name!r} holds no datasets", path=path)
        counts = {len(a) for k, a in arrays.items() if np.ndim(a) >= 1}
        positions = find_column(arrays, SYNONYMS["position"])
        n = len(arrays[positions]) if positions is not None and np.ndim(arrays[positions]) >= 1 else max(counts or {0})
        if "Masses" not in arrays and "Header" in handle and "MassTable" in handle["Header"].attrs:
            table = handle["Header"].attrs["MassTable"]
            if part_type < len(table) and table[part_type] > 0:
                arrays["Masses"] = np.full(n, float(table[part_type]))
                if notes is not None:
                    notes.append(f"masses from the header's MassTable: {float(table[part_type]):g}")
        ragged = [k for k, a in arrays.items() if np.ndim(a) >= 1 and len(a) != n and k not in wanted]
        roles = [k for k in ragged if any(find_column({k: None}, SYNONYMS[role]) for role in ("mass", "h", "density"))]
        if roles:  # a particle property of another length is refused, never dropped (masses 1 instead)
            key = roles[0]
            raise VolVizError(
                f"dataset {key!r} holds {len(arrays[key])} values for {n} particles", path=path, element=name
            )
        for key in ragged:
            arrays.pop(key)
            if notes is not None:
                notes.append(f"dataset {key!r} skipped: not one value per particle")
    particles = particles_from_arrays(arrays, path=path, mapping=mapping, units=units, notes=notes)
    return particles
