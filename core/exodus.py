"""Exodus II meshes (.exo, .e, .ex2, .g, .gen), every time step.

Exodus II is a netCDF layout (Sandia's SEACAS; written by Cubit, MOOSE, Sierra,
ParaView...). Its files are read here with the libraries VolViz bundles: scipy's
netCDF reader for classic and 64-bit-offset files, h5py for netCDF-4 (HDF5) ones;
CDF-5 files get a clear error (convert with ``nccopy -k nc4``). meshio's own Exodus
reader needs the netCDF4 package and reads only the first time step.

The layout (Exodus II manual, appendix "Implementation of EXODUS II with netCDF"):
coordinates ``coordx/coordy/coordz`` (or ``coord``, num_dim x num_nodes); element
blocks ``connect1..N`` (1-based node numbers, attribute ``elem_type``); times
``time_whole``; nodal variables named in ``name_nod_var`` with values
``vals_nod_var1..`` (time x nodes; old files: one ``vals_nod_var``, time x var x
nodes); element variables named in ``name_elem_var`` with values per block
``vals_elem_var<v>eb<b>`` (a block without one leaves the variable out, noted).
Scalars whose names end in x/y/z (``vel_x``, ``velX``...) are also offered as the
vector ``vel``. Quadratic cells keep their corner nodes (Exodus lists them first);
surface, line and sphere blocks are skipped and counted.
"""

from __future__ import annotations

import re
from contextlib import contextmanager
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from .errors import VolVizError
from .fe_mesh import mesh_from_meshio, node_indices

EXODUS_SUFFIXES = (".exo", ".e", ".ex2", ".exii", ".g", ".gen")
# Volume element types by their name's start, and their corner-node counts.
_VOLUME_KINDS = (("HEX", "hexahedron", 8), ("TET", "tetra", 4), ("WEDGE", "wedge", 6), ("PYRA", "pyramid", 5))
_VOLUME_TYPES = {cell_type for _, cell_type, _ in _VOLUME_KINDS}


def is_exodus(path) -> bool:
    return Path(path).suffix.lower() in EXODUS_SUFFIXES


class _NetCDF:
    """Variables of a netCDF file by name, over scipy (classic) or h5py (netCDF-4)."""

    def __init__(self, path: Path):
        self.path = path
        with open(path, "rb") as handle:
            magic = handle.read(4)
        if magic in (b"CDF\x01", b"CDF\x02"):
            from scipy.io import netcdf_file

            self._file = netcdf_file(path, "r", mmap=True)  # a time step reads only its records
            self._variables = self._file.variables
            self._hdf5 = False
        elif magic == b"\x89HDF":
            import h5py

            self._file = h5py.File(path, "r")
            self._variables = {name: item for name, item in self._file.items() if isinstance(item, h5py.Dataset)}
            self._hdf5 = True
        elif magic == b"CDF\x05":
            raise VolVizError("CDF-5 netCDF is not supported: convert it with nccopy -k nc4", path=path)
        else:
            raise VolVizError("not a netCDF file (Exodus II is netCDF)", path=path)

    def close(self) -> None:
        self._variables = {}  # scipy closes its map only when nothing refers to it
        self._file.close()

    def __contains__(self, name: str) -> bool:
        return name in self._variables

    def names(self) -> list[str]:
        return list(self._variables)

    def array(self, name: str, index=()) -> np.ndarray:
        """A copy of the variable, or of ``variable[index]`` (only that part is read)."""
        variable = self._variables[name]
        return np.array(variable[index] if self._hdf5 else variable.data[index])

    def length(self, name: str) -> int:
        variable = self._variables[name]
        return int(variable.shape[0] if variable.shape else 1)

    def texts(self, name: str) -> list[str]:
        """A char variable (n x length) as n stripped strings."""
        chars = self.array(name)
        if chars.ndim == 1:
            chars = chars[None]
        return [b"".join(row).decode("utf-8", "replace").strip("\x00 ") for row in chars.astype("S1")]

    def attribute(self, name: str, key: str) -> str | None:
        variable = self._variables[name]
        value = variable.attrs.get(key) if self._hdf5 else getattr(variable, "_attributes", {}).get(key)
        if value is None:
            return None
        if isinstance(value, np.ndarray):
            value = value.tobytes() if value.dtype.kind == "S" else value.item()
        return value.decode("utf-8", "replace").strip("\x00 ") if isinstance(value, bytes) else str(value)


@contextmanager
def _opened(path: Path):
    if not path.is_file():
        raise VolVizError("file not found", path=path)
    try:
        nc = _NetCDF(path)
    except VolVizError:
        raise
    except Exception as err:  # scipy/h5py raise their own types for damaged files
        raise VolVizError(f"not a readable netCDF file ({type(err).__name__}: {err})", path=path) from None
    try:
        yield nc
    finally:
        nc.close()


def exodus_times(path) -> list[float]:
    """The physical time of each step (``time_whole``); [] for a file without steps."""
    path = Path(path)
    with _opened(path) as nc:
        return [float(t) for t in nc.array("time_whole")] if "time_whole" in nc else []


def _numbered(nc: _NetCDF, prefix: str) -> list[tuple[int, str]]:
    pattern = re.compile(re.escape(prefix) + r"(\d+)$")
    found = [(int(m.group(1)), name) for name in nc.names() if (m := pattern.match(name))]
    return sorted(found)


def _points(nc: _NetCDF, path: Path) -> np.ndarray:
    if "coord" in nc:
        coords = nc.array("coord").astype(np.float64)
        if coords.ndim != 2 or not 1 <= coords.shape[0] <= 3:
            raise VolVizError(
                f"coord has shape {coords.shape}: (num_dim, num_nodes) expected, num_dim 1 to 3",
                path=path,
                element="coordinates",
            )
        return np.column_stack([coords.T, np.zeros((coords.shape[1], 3 - coords.shape[0]))])
    axes = [nc.array(f"coord{a}").astype(np.float64) if f"coord{a}" in nc else None for a in "xyz"]
    if axes[0] is None:
        raise VolVizError("no node coordinates (coordx or coord)", path=path, element="coordinates")
    for axis, values in zip("xyz", axes, strict=True):
        if values is not None and (values.ndim != 1 or values.shape != axes[0].shape):
            raise VolVizError(
                f"coord{axis} has shape {values.shape}: one value per node expected (rank 1, as long as coordx "
                f"{axes[0].shape})",
                path=path,
                element="coordinates",
            )
    return np.column_stack([a if a is not None else np.zeros_like(axes[0]) for a in axes])


def _blocks(nc: _NetCDF, path: Path, notes) -> list:
    """Cell blocks (type, 0-based corner nodes), surface blocks under their own type name."""
    blocks = []
    for number, name in _numbered(nc, "connect"):
        elem_type = (nc.attribute(name, "elem_type") or "").upper()
        label = f"element block {number}"
        nodes = node_indices(nc.array(name), path, label, "node number") - 1  # Exodus numbers nodes from 1
        if nodes.ndim != 2:
            raise VolVizError(f"connectivity of shape {nodes.shape}", path=path, element=label)
        kind = next(((k, n) for start, k, n in _VOLUME_KINDS if elem_type.startswith(start)), None)
        if kind is None:
            blocks.append(SimpleNamespace(type=elem_type.lower() or "unknown", data=nodes, label=label))
            continue
        cell_type, corners = kind
        if len(nodes) == 0:  # a block of no cells (its node count then says nothing): noted, skipped
            blocks.append(SimpleNamespace(type=cell_type, data=np.zeros((0, corners), np.int64), label=label))
            continue
        if nodes.shape[1] < corners:
            raise VolVizError(
                f"{elem_type} cells with {nodes.shape[1]} nodes (a {cell_type} has {corners} corners)",
                path=path,
                element=f"element block {number}",
            )
        if nodes.shape[1] > corners and notes is not None:
            notes.append(f"{len(nodes)} {elem_type} cells of block {number} used as {cell_type} (their corner nodes)")
        blocks.append(SimpleNamespace(type=cell_type, data=nodes[:, :corners], label=label))
    return blocks


def _step_values(nc: _NetCDF, name: str, step: int, path: Path, element: str) -> np.ndarray:
    if not 0 <= step < nc.length(name):
        raise VolVizError(f"time step {step} of {nc.length(name)}", path=path, element=element)
    return nc.array(name, step).astype(np.float64)


def _vectors(scalars: dict) -> dict:
    """Scalars named <base>x/y/z (or _x...) joined as the vector <base>; the rest kept."""
    fields, used = {}, set()
    for name in scalars:
        match = re.match(r"(.+?)(_?)([xX])$", name)
        if not match:
            continue
        base, sep, x = match.groups()
        names = [f"{base}{sep}{c if x == 'x' else c.upper()}" for c in "xyz"]
        if all(n in scalars for n in names):
            fields[base.rstrip("_")] = np.column_stack([scalars[n] for n in names])
            used.update(names)
    fields.update({name: values for name, values in scalars.items() if name not in used})
    return fields


def read_exodus(path, *, time_step: int | None = None, notes=None):
    """The FEMesh of an Exodus II file at ``time_step`` (0-based; default the first)."""
    path = Path(path)
    step = 0 if time_step is None else int(time_step)
    with _opened(path) as nc:
        steps = nc.length("time_whole") if "time_whole" in nc else 0
        if time_step is not None and not 0 <= step < max(steps, 1):
            raise VolVizError(f"time step {step} of {steps}", path=path, element="time step")
        points = _points(nc, path)
        blocks = _blocks(nc, path, notes)
        point_scalars = {}
        if steps and "name_nod_var" in nc:
            names = nc.texts("name_nod_var")
            if "vals_nod_var" in nc:  # the old layout: time x variable x node
                combined = _step_values(nc, "vals_nod_var", step, path, "nodal variables")
                point_scalars = {n: combined[k] for k, n in enumerate(names)}
            else:
                for k, n in enumerate(names):
                    if f"vals_nod_var{k + 1}" in nc:
                        point_scalars[n] = _step_values(nc, f"vals_nod_var{k + 1}", step, path, f"nodal variable {n!r}")
        cell_scalars = {}
        if steps and "name_elem_var" in nc:
            for k, n in enumerate(nc.texts("name_elem_var")):
                parts = []
                for b, block in enumerate(blocks):
                    key = f"vals_elem_var{k + 1}eb{b + 1}"
                    if key in nc:
                        parts.append(_step_values(nc, key, step, path, f"element variable {n!r}"))
                    elif block.type in _VOLUME_TYPES:
                        parts = None
                        break
                    else:
                        parts.append(np.zeros(len(block.data)))  # a skipped surface block
                if parts is None:
                    if notes is not None:
                        notes.append(f"element variable {n!r} skipped: not defined on every volume block")
                    continue
                cell_scalars[n] = parts
        mesh = SimpleNamespace(
            points=points,
            cells=blocks,
            point_data=_vectors(point_scalars),
            cell_data=_joined_cell_vectors(cell_scalars),
        )
    return mesh_from_meshio(mesh, path, notes)


def _joined_cell_vectors(cell_scalars: dict) -> dict:
    """Per-block element variables, x/y/z components joined as vectors block by block."""
    if not cell_scalars:
        return {}
    names = list(cell_scalars)
    per_block = [_vectors({n: cell_scalars[n][b] for n in names}) for b in range(len(cell_scalars[names[0]]))]
    return {name: [block[name] for block in per_block] for name in per_block[0]}
