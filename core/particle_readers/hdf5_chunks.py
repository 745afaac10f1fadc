"""An HDF5 particle file read a slice of rows at a time, for snapshots larger than memory.

``read_hdf5`` reads every dataset of the group whole; a snapshot of 10^8 particles holds
2.4 GB of float64 positions alone. ``HDF5Rows`` resolves the same group, columns and
roles (SWIFT / Gadget / AREPO ``PartType<N>``, ``--columns``, the header's ``MassTable``,
the length unit) once, keeps only the datasets a resample needs (positions, masses,
smoothing lengths, densities and the fields asked for), checks that each holds one value
a particle and is stored in the file, and then hands out ``Particles`` for rows
``[start, stop)`` (h5py reads the slice through the dataset's own chunks).
"""

from __future__ import annotations

import h5py
import numpy as np

from ..errors import VolVizError
from ..particles import DENSITY_FIELD
from .columns import SYNONYMS, find_column, particles_from_arrays
from .hdf5_snapshots import _check_link, _length_unit, _refuse_missing_part_type, _unit


class HDF5Rows:
    """``with HDF5Rows(path, fields=..., vectors=...) as rows: rows.read(start, stop)``.

    count : particles in the group; ``read`` returns ``Particles`` of the rows asked for,
    with the same names, units and length unit as ``read_hdf5`` gives them.
    """

    def __init__(self, path, *, columns=None, part_type: int = 0, group: str | None = None, fields=(), vectors=()):
        self.path = path
        try:
            self._file = h5py.File(path, "r")
        except OSError as err:
            raise VolVizError(f"not a readable HDF5 file ({err})", path=path) from None
        try:
            self._open(dict(columns or {}), part_type, group, tuple(fields), tuple(vectors))
        except BaseException:
            self._file.close()
            raise

    def _open(self, mapping, part_type, group, fields, vectors) -> None:
        handle, path = self._file, self.path
        if group is None and f"PartType{part_type}" not in handle:
            _refuse_missing_part_type(handle, part_type, path)
        name = group or (f"PartType{part_type}" if f"PartType{part_type}" in handle else "/")
        if name not in handle or not isinstance(handle[name], h5py.Group):
            raise VolVizError(f"no group {name!r}", path=path)
        source = handle[name]
        datasets = {}
        for key in source:
            _check_link(source, key, path)
            if isinstance(source[key], h5py.Dataset) and source[key].ndim in (1, 2):
                datasets[key] = source[key]
        for key in mapping.values():
            target = handle[key] if key.startswith("/") else source.get(key)
            if not isinstance(target, h5py.Dataset):
                raise VolVizError(f"no dataset {key!r}", path=path, element="columns")
            datasets[key] = target
        self.mapping = mapping
        # Which datasets a resample reads: the roles, then the fields asked for as a
        # one-row read of every dataset names them (velocity triplets, vx/vy/vz, aliases).
        probe = particles_from_arrays(
            {k: d[:1] for k, d in datasets.items() if len(d)}, path=path, mapping=mapping, units={}
        )
        keep = set(mapping.values())
        for role in ("position", "x", "y", "z", "mass", "h", "density"):
            if role not in mapping:
                found = find_column(datasets, SYNONYMS[role])
                if found is not None:
                    keep.add(found)
        for field in fields:
            if field != DENSITY_FIELD:
                probe.field_values(field)  # a clear error for a field the file lacks
                keep |= _datasets_of(probe, field, datasets)
        for vector in vectors:
            keep |= _datasets_of(probe, probe.vector_named(vector), datasets)
        self.datasets = {k: datasets[k] for k in datasets if k in keep}
        positions = find_column(self.datasets, SYNONYMS["position"]) if "x" not in mapping else mapping["x"]
        if positions is None:
            positions = mapping.get("position") or next(iter(self.datasets))
        self.count = int(self.datasets[positions].shape[0])
        for key, dataset in self.datasets.items():
            if dataset.shape[0] != self.count:
                raise VolVizError(
                    f"dataset {key!r} holds {dataset.shape[0]} values for {self.count} particles",
                    path=path,
                    element=name,
                )
            if dataset.external or (dataset.is_virtual and any(s.file_name != "." for s in dataset.virtual_sources())):
                raise VolVizError(
                    "stored outside the file: read out of core only from datasets the file holds", path=path,
                    element=key,
                )  # fmt: skip
            if dataset.size and not dataset.is_virtual and dataset.id.get_storage_size() == 0:
                raise VolVizError(f"declares {dataset.shape} values but holds none (never written)", path=path,
                                  element=key)  # fmt: skip
        self.units = {k: _unit(d) for k, d in self.datasets.items()}
        self.table_mass = None
        if find_column(self.datasets, SYNONYMS["mass"]) is None and "mass" not in mapping and "Header" in handle:
            table = handle["Header"].attrs.get("MassTable")
            if table is not None and part_type < len(table) and table[part_type] > 0:
                self.table_mass = float(table[part_type])
        length = _length_unit(handle, path)
        self.length_unit, self.metres_per_unit = ("", 1.0) if length is None else length[:2]
        self.group = name
        self.cells, self.cell_note = _cell_ranges(handle, name, self.count)

    @property
    def row_bytes(self) -> int:
        """Bytes a particle's values take as read (float64 after particles_from_arrays)."""
        return sum(8 * (1 if d.ndim == 1 else d.shape[1]) for d in self.datasets.values()) + 8

    def read(self, start: int, stop: int):
        """``Particles`` of rows [start, stop); a bad value is named by its row in the file."""
        arrays = {k: d[start:stop] for k, d in self.datasets.items()}
        if self.table_mass is not None:
            arrays["Masses"] = np.full(stop - start, self.table_mass)
        try:
            return particles_from_arrays(
                arrays, path=self.path, mapping=self.mapping, units=self.units, length_unit=self.length_unit,
                metres_per_unit=self.metres_per_unit,
            )  # fmt: skip
        except VolVizError as err:
            raise VolVizError(f"{err.reason} (in rows {start}..{stop - 1} of {self.group})", path=self.path,
                              element=err.element) from None  # fmt: skip

    def read_ranges(self, ranges, start: int, stop: int):
        """``Particles`` of rows [start, stop) of the concatenation of row ``ranges``."""
        pieces, at = [], 0
        for a, b in ranges:
            lo, hi = max(a, a + start - at), min(b, a + stop - at)
            if lo < hi:
                pieces.append((lo, hi))
            at += b - a
            if at >= stop:
                break
        if len(pieces) == 1:
            return self.read(*pieces[0])
        arrays = {k: np.concatenate([d[a:b] for a, b in pieces]) for k, d in self.datasets.items()}
        if self.table_mass is not None:
            arrays["Masses"] = np.full(stop - start, self.table_mass)
        return particles_from_arrays(
            arrays, path=self.path, mapping=self.mapping, units=self.units, length_unit=self.length_unit,
            metres_per_unit=self.metres_per_unit,
        )  # fmt: skip

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _datasets_of(probe, field: str, datasets: dict) -> set:
    """The datasets a field of ``probe`` comes from: its own, or its x/y/z triplet's."""
    base = field if field in probe.fields else field.rpartition("_")[0]
    if base in datasets:
        return {base}
    found = set()
    for suffix in ("x", "y", "z"):
        for key in datasets:
            if key.lower() in (f"{base}_{suffix}", f"v{suffix}", f"vel{suffix}", f"vel_{suffix}"):
                found.add(key)
    return found


def _cell_ranges(handle, group: str, count: int):
    """(the (start, stop) row range of each of SWIFT's top-level cells, in file order, or None;
    a note where the file has cell metadata VolViz does not use). SWIFT writes ``Cells/Counts``
    and ``Cells/Offsets`` per particle type: its particles sorted by cell, each cell's a
    contiguous run. Used only where the runs tile the group's rows exactly; which cells a tile
    needs is decided from the particles read, not from the cells' stated centres."""
    kind = group.strip("/")
    cells = handle.get("Cells")
    if not isinstance(cells, h5py.Group) or not kind.startswith("PartType"):
        return None, ""
    counts, offsets = cells.get(f"Counts/{kind}"), cells.get(f"Offsets/{kind}")
    if not isinstance(counts, h5py.Dataset) or not isinstance(offsets, h5py.Dataset):
        return None, ""
    counts, offsets = np.asarray(counts[()], dtype=np.int64).ravel(), np.asarray(offsets[()], dtype=np.int64).ravel()
    order = np.argsort(offsets, kind="stable")
    counts, offsets = counts[order], offsets[order]
    keep = counts > 0
    counts, offsets = counts[keep], offsets[keep]
    if (
        len(counts) != len(offsets)
        or not len(counts)
        or offsets[0] != 0
        or np.any(offsets[1:] != offsets[:-1] + counts[:-1])
        or offsets[-1] + counts[-1] != count
    ):
        return None, f"Cells/Offsets/{kind} and Counts/{kind} do not tile the {count} rows: cells not used"
    return np.stack([offsets, offsets + counts], axis=1), ""
