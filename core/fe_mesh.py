"""The FEMesh type: an unstructured volume mesh of linear cells, validated once,
and its reading through meshio.

points : (P, 3) float64 world positions
cells : dict cell type -> (C, k) int64 node indices, the types of CELL_NODES
    (quadratic cells keep their corner nodes: meshio lists those first)
cell_ids : dict cell type -> (C,) int64 global cell index (file order across blocks)
point_data : name -> (P,) or (P, 3) float64
cell_data : name -> (total cells,) or (total cells, 3) float64, in global cell order
units : name -> unit text where the file has one

A vector field ``v`` is offered as ``v`` (its magnitude) and ``v_x``, ``v_y``, ``v_z``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError

# Linear cell types and their corner-node counts (VTK / meshio node order).
CELL_NODES = {"tetra": 4, "hexahedron": 8, "wedge": 6, "pyramid": 5}
# Quadratic (and higher) cells: the linear cell of their corner nodes.
QUADRATIC = {
    "tetra10": "tetra",
    "hexahedron20": "hexahedron",
    "hexahedron27": "hexahedron",
    "wedge15": "wedge",
    "wedge18": "wedge",
    "pyramid13": "pyramid",
    "pyramid14": "pyramid",
}
SURFACE_AND_LINE = {"vertex", "line", "line3", "triangle", "triangle6", "quad", "quad8", "quad9", "polygon"}
COMPONENTS = ("x", "y", "z")


@dataclass(frozen=True)
class FEMesh:
    points: np.ndarray
    cells: dict
    cell_ids: dict
    point_data: dict = field(default_factory=dict)
    cell_data: dict = field(default_factory=dict)
    units: dict = field(default_factory=dict)
    path: str | None = None

    @property
    def cell_count(self) -> int:
        return int(sum(len(c) for c in self.cells.values()))

    def field_names(self) -> list[str]:
        names = []
        for data in (self.point_data, self.cell_data):
            for name, values in data.items():
                names.append(name)
                if values.ndim == 2:
                    names += [f"{name}_{c}" for c in COMPONENTS]
        return names

    def vector_names(self) -> list[str]:
        """The point and cell data of 3 components (vectors)."""
        return [n for data in (self.point_data, self.cell_data) for n, v in data.items() if v.ndim == 2]

    def field(self, name: str) -> tuple[str, np.ndarray]:
        """('point' | 'cell', (P,) or (C,) float64 values) of a field, magnitude or component."""
        for kind, data in (("point", self.point_data), ("cell", self.cell_data)):
            if name in data:
                values = data[name]
                return kind, values if values.ndim == 1 else np.linalg.norm(values, axis=1)
            base, _, comp = name.rpartition("_")
            if base in data and data[base].ndim == 2 and comp in COMPONENTS:
                return kind, data[base][:, COMPONENTS.index(comp)]
        raise VolVizError(
            f"no field {name!r} (available: {', '.join(self.field_names())})", path=self.path, element="fields"
        )


def _finite(values, path, element):
    bad = ~np.isfinite(values)
    if bad.any():
        index = int(np.flatnonzero(bad.reshape(len(values), -1).any(axis=1))[0])
        raise VolVizError(f"value {values[index]} is not finite", path=path, element=f"{element} at {index}")


def node_indices(values, path, element: str, what: str = "node index") -> np.ndarray:
    """Connectivity as int64 node indices: integers as they are, floats only where every one is
    a whole number (casting n + 0.7 to n would wire the cell to another node), anything else
    refused naming ``element``."""
    values = np.asarray(values)
    if values.dtype.kind in "iu":
        return values.astype(np.int64)
    if values.dtype.kind != "f":
        raise VolVizError(f"connectivity of {values.dtype} is not node numbers", path=path, element=element)
    whole = np.isfinite(values) & (values == np.round(values)) & (np.abs(values) < 2.0**62)
    if not whole.all():
        bad = float(values[~whole].flat[0])
        raise VolVizError(f"{what} {bad:g} is not a whole number", path=path, element=element)
    return values.astype(np.int64)


def mesh_from_meshio(mesh, path=None, notes=None) -> FEMesh:
    """An FEMesh of the volume cells of a ``meshio.Mesh`` (surface and line cells are skipped)."""
    points = np.asarray(mesh.points, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0:
        raise VolVizError("the mesh has no points", path=path, element="points")
    if points.shape[1] == 2:
        points = np.column_stack([points, np.zeros(len(points))])
    _finite(points, path, "point")
    cells, ids, kept_blocks = {}, {}, []
    global_index = 0
    skipped, empty = {}, []
    for block_index, block in enumerate(mesh.cells):
        kind = block.type
        label = getattr(block, "label", None) or f"{kind} block {block_index}"
        if np.size(block.data) == 0:  # no cells: nothing to read, said (a mesh of nothing is refused below)
            empty.append(label)
            if notes is not None:
                notes.append(f"{label} holds no cells: skipped")
            continue
        data = node_indices(block.data, path, label)
        if kind in QUADRATIC:
            linear = QUADRATIC[kind]
            if notes is not None:
                notes.append(f"{len(data)} {kind} cells used as {linear} (their corner nodes)")
            data = data[:, : CELL_NODES[linear]]
            kind = linear
        if kind not in CELL_NODES:
            skipped[kind] = skipped.get(kind, 0) + len(data)
            continue
        if data.ndim != 2 or data.shape[1] != CELL_NODES[kind]:
            shape = data.shape[1] if data.ndim == 2 else data.shape
            raise VolVizError(
                f"{shape} nodes per cell where a {kind} has {CELL_NODES[kind]}",
                path=path,
                element=f"{block.type} block {block_index}",
            )
        if data.size and (data.min() < 0 or data.max() >= len(points)):
            bad = int(np.flatnonzero((data < 0).any(axis=1) | (data >= len(points)).any(axis=1))[0])
            raise VolVizError(
                f"node index out of range (the mesh has {len(points)} points)",
                path=path,
                element=f"{block.type} cell {bad} of block {block_index}",
            )
        cells.setdefault(kind, []).append(data)
        ids.setdefault(kind, []).append(np.arange(global_index, global_index + len(data)))
        kept_blocks.append(block_index)
        global_index += len(data)
    if not cells and empty and not skipped:
        raise VolVizError(f"holds no cells: its blocks ({', '.join(empty)}) are empty", path=path, element="cells")
    if not cells:
        raise VolVizError(
            f"no volume cells (tetra, hexahedron, wedge, pyramid); found {', '.join(skipped) or 'none'}",
            path=path,
            element="cells",
        )
    if skipped and notes is not None:
        notes.append("skipped non-volume cells: " + ", ".join(f"{n} {k}" for k, n in skipped.items()))
    cells = {k: np.concatenate(v) for k, v in cells.items()}
    ids = {k: np.concatenate(v) for k, v in ids.items()}
    point_data = {}
    for name, values in mesh.point_data.items():
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 2 and values.shape[1] == 1:
            values = values[:, 0]
        if values.ndim == 0 or values.shape[0] != len(points):  # another length: refused, never dropped
            count = values.shape[0] if values.ndim else 1
            raise VolVizError(f"{count} values for {len(points)} points", path=path, element=f"point data {name!r}")
        if values.ndim > 2 or (values.ndim == 2 and values.shape[1] != 3):
            if notes is not None:
                notes.append(f"point data {name!r} of shape {values.shape} skipped")
            continue
        _finite(values, path, f"point data {name!r}")
        point_data[name] = values
    cell_data = {}
    for name, blocks in mesh.cell_data.items():
        parts = [np.asarray(blocks[b], dtype=np.float64) for b in kept_blocks if b < len(blocks)]
        if len(parts) != len(kept_blocks):
            continue
        for b, part in zip(kept_blocks, parts, strict=True):
            if part.ndim == 0 or len(part) != len(mesh.cells[b].data):
                raise VolVizError(
                    f"{part.shape[0] if part.ndim else 1} values for the {len(mesh.cells[b].data)} cells of block {b}",
                    path=path,
                    element=f"cell data {name!r}",
                )
        values = np.concatenate([p.reshape(len(p), -1) for p in parts])
        if values.shape[1] == 1:
            values = values[:, 0]
        elif values.shape[1] != 3:
            if notes is not None:
                notes.append(f"cell data {name!r} with {values.shape[1]} components skipped")
            continue
        _finite(values, path, f"cell data {name!r}")
        cell_data[name] = values
    return FEMesh(points, cells, ids, point_data, cell_data, {}, None if path is None else str(path))
