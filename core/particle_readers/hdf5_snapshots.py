"""HDF5 particle files through h5py.

* SWIFT / Gadget / AREPO layouts (a ``PartType<N>`` group, detected by
  itself): ``Coordinates``, ``Masses`` (or the header's ``MassTable``),
  ``SmoothingLength(s)``, ``Density``/``Densities``, ``InternalEnergy``,
  ``Velocities`` and every other per-particle dataset of the group as a
  field; units from SWIFT's "Expression for physical CGS units" attribute; the length
  unit from SWIFT's ``Units`` group (``Unit length in cgs (U_L)``) or Gadget-4's
  ``UnitLength_in_cm`` (``Parameters``, ``Header``), named (``length_unit_of_cm``), the
  positions kept in it. A ``PartType<N>`` the file lacks is refused naming those it holds.
* Any other layout: the datasets of ``group`` (default the root), named by
  ``--columns`` where they do not use the common names.
"""

from __future__ import annotations

import re

import h5py
import numpy as np

from ..errors import VolVizError
from ..memory_budget import available_memory_bytes
from ..particles import length_unit_of_cm
from ..readers.input_checks import data_file_beside
from .columns import SYNONYMS, find_column, particles_from_arrays

UNIT_ATTRIBUTES = ("Expression for physical CGS units", "units", "Units", "unit")
# Where snapshots state their length unit in centimetres: (group, attribute), first found wins
# (SWIFT's Units and InternalCodeUnits groups, Gadget-4's Parameters and Header).
LENGTH_UNIT_ATTRIBUTES = (
    ("Units", "Unit length in cgs (U_L)"),
    ("InternalCodeUnits", "Unit length in cgs (U_L)"),
    ("Parameters", "UnitLength_in_cm"),
    ("Header", "UnitLength_in_cm"),
)
# What the particle types of SWIFT, Gadget and AREPO snapshots hold (the ones they agree on).
PART_TYPE_NAMES = {0: "gas", 1: "dark matter", 4: "stars", 5: "black holes"}


def _length_unit(handle, path) -> tuple[str, float, str] | None:
    """(name, metres in one, where it was read) of the length unit a snapshot states (U_L in
    cm), or None where it states none; refused where it is not one positive number."""
    for group, key in LENGTH_UNIT_ATTRIBUTES:
        if group not in handle or not isinstance(handle[group], h5py.Group) or key not in handle[group].attrs:
            continue
        value = np.asarray(handle[group].attrs[key]).reshape(-1)
        if value.size != 1 or value.dtype.kind not in "iuf" or not (np.isfinite(value[0]) and value[0] > 0):
            raise VolVizError(
                f"{key} {value.tolist()} is not a length in cm (one positive number)", path=path, element=group
            )
        u_l = float(value[0])
        return length_unit_of_cm(u_l), u_l * 1e-2, f"{group}/{key} = {u_l:.8g} cm"
    return None


def _part_types(handle, path) -> list[tuple[int, int | None]]:
    """(N, particles) of each PartType<N> group of the file, in order of N; the count from its
    Coordinates, else the header's NumPart_ThisFile (None where neither says)."""
    header = handle.get("Header")
    table = header.attrs.get("NumPart_ThisFile") if isinstance(header, h5py.Group) else None
    found = []
    for key in handle:
        match = re.fullmatch(r"PartType(\d+)", key)
        if match is None:
            continue
        _check_link(handle, key, path)
        if not isinstance(handle.get(key), h5py.Group):
            continue
        kind, count = int(match.group(1)), None
        coordinates = handle[key].get("Coordinates")
        if isinstance(coordinates, h5py.Dataset) and coordinates.ndim >= 1:
            count = int(coordinates.shape[0])
        elif table is not None and np.ndim(table) == 1 and kind < len(table):
            count = int(table[kind])
        found.append((kind, count))
    return sorted(found)


def _part_type_text(kind: int, count: int | None) -> str:
    """'PartType0 (gas, 1000 particles)': the group, what it holds, how many."""
    parts = ([PART_TYPE_NAMES[kind]] if kind in PART_TYPE_NAMES else []) + (
        [f"{count} particles"] if count is not None else []
    )
    return f"PartType{kind}" + (f" ({', '.join(parts)})" if parts else "")


def _refuse_missing_part_type(handle, part_type: int, path) -> None:
    """A PartType group asked for that the file lacks, where it holds others: name those."""
    held = _part_types(handle, path)
    if not held:
        return
    listed = ", ".join(_part_type_text(kind, count) for kind, count in held)
    give = " or ".join(str(kind) for kind, _ in held)
    raise VolVizError(
        f"no PartType{part_type} group: the file holds {listed}; give --part-type {give} (Particle Type in the "
        "import dialog)",
        path=path,
        element="part type",
    )


def _unit(dataset) -> str:
    for key in UNIT_ATTRIBUTES:
        if key in dataset.attrs:
            value = dataset.attrs[key]
            return value.decode() if isinstance(value, bytes) else str(value)
    return ""


def _check_link(group, key: str, path) -> None:
    """An external link may only lead to a regular file in the HDF5 file's folder or below it
    (``data_file_beside``): h5py follows it to any file otherwise (``/etc/passwd``'s
    neighbours, a FIFO)."""
    link = group.get(key, getlink=True)
    if isinstance(link, h5py.ExternalLink):
        data_file_beside(path, link.filename, f"external link {key!r} to")


def _values(dataset, path) -> np.ndarray:
    """A dataset's values, refused before reading when they would come from outside the
    file's folder (external storage, a virtual dataset's sources), when the file does not
    hold them (declared, never written: h5py would hand back its fill value), or when they
    cannot fit in half the memory available."""
    name = dataset.name
    if dataset.is_virtual:
        for source in dataset.virtual_sources():
            if source.file_name != ".":
                data_file_beside(path, source.file_name, f"virtual dataset {name!r}'s source")
    nbytes = int(dataset.size) * dataset.dtype.itemsize
    if nbytes > available_memory_bytes() // 2:
        raise VolVizError(
            f"declares {dataset.shape} values of {dataset.dtype} ({nbytes / 2**30:.1f} GiB), past half the "
            "memory available: refused before reading (resample it out of core: --memory-budget SIZE)",
            path=path,
            element=name,
        )
    if dataset.external:
        return _external_values(dataset, path)
    if nbytes and not dataset.is_virtual and dataset.id.get_storage_size() == 0:
        raise VolVizError(f"declares {dataset.shape} values but holds none (never written)", path=path, element=name)
    return dataset[()]


def _external_values(dataset, path) -> np.ndarray:
    """A dataset stored in raw files beside the HDF5 file, read here: each file checked
    (``data_file_beside``, relative to the HDF5 file's folder, where HDF5 itself would take
    the working directory) and holding its segment, the segments together its values."""
    nbytes = int(dataset.size) * dataset.dtype.itemsize
    segments, held = [], 0
    for file_name, offset, size in dataset.external:
        name = file_name.decode() if isinstance(file_name, bytes) else str(file_name)
        target = data_file_beside(path, name, f"external storage of {dataset.name!r} in")
        take = min(int(size), nbytes - held)
        if take <= 0:
            break
        with open(target, "rb") as handle:
            handle.seek(int(offset))
            data = handle.read(take)
        if len(data) < take:
            raise VolVizError(
                f"external file {name!r} holds {len(data)} of the {take} bytes from byte {offset}",
                path=path,
                element=dataset.name,
            )
        segments.append(data)
        held += take
    if held < nbytes:
        raise VolVizError(f"external storage holds {held} of {nbytes} bytes", path=path, element=dataset.name)
    return np.frombuffer(b"".join(segments), dtype=dataset.dtype).reshape(dataset.shape).copy()


def _check_header_count(handle, group: str, positions, count: int, path) -> None:
    """A Gadget/SWIFT header's NumPart_ThisFile must count the particles of the group read."""
    match = re.fullmatch(r"/?PartType(\d+)", group)
    if match is None or positions is None or "Header" not in handle:
        return
    table = handle["Header"].attrs.get("NumPart_ThisFile")
    kind = int(match.group(1))
    if table is None or np.ndim(table) != 1 or kind >= len(table):
        return
    if int(table[kind]) != count:
        raise VolVizError(
            f"the header's NumPart_ThisFile says {int(table[kind])} particles of type {kind}, but {positions!r} holds "
            f"{count}: one of them lies, or the file is cut short",
            path=path,
            element="Header",
        )


def read_hdf5(path, *, columns=None, part_type: int = 0, group: str | None = None, notes=None, **_):
    try:
        handle = h5py.File(path, "r")
    except OSError as err:
        raise VolVizError(f"not a readable HDF5 file ({err})", path=path) from None
    with handle:
        if group is None and f"PartType{part_type}" not in handle:
            _refuse_missing_part_type(handle, part_type, path)
        name = group or (f"PartType{part_type}" if f"PartType{part_type}" in handle else "/")
        if name != "/" and name.strip("/") in handle:
            _check_link(handle, name.strip("/"), path)
        if name not in handle:
            types = [k for k in handle if k.startswith("PartType")]
            raise VolVizError(f"no group {name!r} (particle groups: {', '.join(types) or 'none'})", path=path)
        source = handle[name]
        mapping = dict(columns or {})
        wanted = {v for v in mapping.values()}
        arrays, units = {}, {}
        for key in wanted:
            parent, _, leaf = key.rpartition("/")
            owner = handle[parent or "/"] if key.startswith("/") else source
            if leaf in owner:
                _check_link(owner, leaf, path)
            target = handle[key] if key.startswith("/") else source.get(key)
            if not isinstance(target, h5py.Dataset):
                raise VolVizError(f"no dataset {key!r}", path=path, element="columns")
            arrays[key] = _values(target, path)
            units[key] = _unit(target)
        for key in source:
            _check_link(source, key, path)
            dataset = source[key]
            if isinstance(dataset, h5py.Dataset) and dataset.ndim in (1, 2) and key not in arrays:
                arrays[key] = _values(dataset, path)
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
        _check_header_count(handle, name, positions, n, path)
        ragged = [k for k, a in arrays.items() if np.ndim(a) >= 1 and len(a) != n and k not in wanted]
        roles = [k for k in ragged if any(find_column({k: None}, SYNONYMS[role]) for role in ("mass", "h", "density"))]
        # A particle property of another length is refused, never dropped (masses 1 instead); so is
        # any longer dataset (the positions may be the part cut short), and in a PartType group,
        # where every dataset holds one value a particle, any other length.
        lying = roles + [k for k in ragged if len(arrays[k]) > n or name.strip("/").startswith("PartType")]
        if lying:
            key = lying[0]
            raise VolVizError(
                f"dataset {key!r} holds {len(arrays[key])} values for {n} particles"
                + (f" (the length of {positions!r})" if positions is not None else ""),
                path=path,
                element=name,
            )
        for key in ragged:
            arrays.pop(key)
            if notes is not None:
                notes.append(f"dataset {key!r} skipped: not one value per particle")
        length = _length_unit(handle, path)
    unit, metres = ("", 1.0) if length is None else length[:2]
    if length is not None and notes is not None:
        notes.append(f"lengths in {unit} (U_L from {length[2]}): positions kept in {unit}, one Blender unit each")
    return particles_from_arrays(
        arrays, path=path, mapping=mapping, units=units, notes=notes, length_unit=unit, metres_per_unit=metres
    )
