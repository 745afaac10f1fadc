"""Scan conversion of finite-element meshes to grids: the plan the GPU pass and
the CPU reference share, and the CPU reference itself (vectorised numpy, float64).

A voxel belongs to the cell with the lowest index among those that contain its
centre (inside test in reference coordinates with slack ``INSIDE_EPS``, the
same rule on the GPU, so ties on shared faces are decided alike); its value is
that cell's own interpolation there (point data) or the cell's value (cell
data). Voxels in no cell are inactive (0). A cell that contains no voxel
centre at all (smaller or thinner than a voxel) still counts: the voxel
holding its centroid, when no cell owns it, gets the volume-weighted mean of
such cells' centroid values, so a mesh far finer than the grid still fills it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import VolVizError
from .fe_cells import (
    INSIDE_EPS,
    Primitives,
    hex_shape,
    inside_reference,
    inverse_map,
    primitives_of,
    tet_volumes,
    wedge_shape,
)
from .fe_mesh import FEMesh
from .sph_grid import ResampleGrid

NO_OWNER = np.iinfo(np.int64).max
CPU_BLOCK = 1 << 19
NODES = {"tetra": 4, "hexahedron": 8, "wedge": 6}


@dataclass(frozen=True)
class ScanPlan:
    grid: ResampleGrid
    primitives: Primitives
    index_points: np.ndarray  # (P, 3) mesh points in voxel index coordinates
    fields: tuple  # (name, 'point' | 'cell', values)
    cell_count: int


@dataclass
class ScanReport:
    cells: int
    active_voxels: int = 0
    sub_voxel_cells: int = 0
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        return {
            "cells": self.cells,
            "active_voxels": self.active_voxels,
            "sub_voxel_cells": self.sub_voxel_cells,
            "notes": list(self.notes),
        }


def plan_scan(mesh: FEMesh, grid: ResampleGrid, fields) -> ScanPlan:
    fields = list(dict.fromkeys(fields))
    if not fields:
        raise VolVizError("no fields to convert", element="fields")
    resolved = tuple((name, *mesh.field(name)) for name in fields)
    prims = primitives_of(mesh)
    if not prims.nodes:
        raise VolVizError("every cell is degenerate", path=mesh.path, element="cells")
    index_points = grid.to_index(mesh.points)
    return ScanPlan(grid, prims, index_points, resolved, mesh.cell_count)


def flat_index(ijk: np.ndarray, shape) -> np.ndarray:
    """Flat index of (n, 3) voxel indices in the C-ordered [i, j, k] grid (k fastest: the
    order the GPU images hold too, as they store the grid with its axes reversed)."""
    return (ijk[:, 0] * shape[1] + ijk[:, 1]) * shape[2] + ijk[:, 2]


def _tet_barycentric(corners, points):
    """(n, m, 4) barycentric coordinates of (n, m, 3) points in (n, 4, 3) tetrahedra."""
    t = np.stack([corners[:, i] - corners[:, 0] for i in (1, 2, 3)], axis=-1)  # (n, 3, 3)
    inv = np.linalg.inv(t)
    lam = np.einsum("nij,nmj->nmi", inv, points - corners[:, None, 0])
    return np.concatenate([1.0 - lam.sum(axis=-1, keepdims=True), lam], axis=-1)


def _weights(kind, corners, points):
    """(weights (n, m, k), inside (n, m))."""
    if kind == "tetra":
        lam = _tet_barycentric(corners, points)
        return lam, np.all(lam >= -INSIDE_EPS, axis=-1)
    xi, converged = inverse_map(kind, corners, points)
    shape = hex_shape if kind == "hexahedron" else wedge_shape
    return shape(xi), converged & inside_reference(kind, xi)


def inside_pairs(plan: ScanPlan):
    """Every (voxel, primitive) with the voxel centre inside: flat voxel index, cell index,
    node indices (padded to 8) and interpolation weights; and the hit count per cell."""
    shape = np.asarray(plan.grid.shape)
    out_flat, out_cell, out_nodes, out_w = [], [], [], []
    hits = np.zeros(plan.cell_count, dtype=np.int64)
    for kind, nodes in plan.primitives.nodes.items():
        cells = plan.primitives.cell[kind]
        corners = plan.index_points[nodes]
        lo = np.clip(np.ceil(corners.min(axis=1) - 1e-9), 0, shape - 1).astype(np.int64)
        hi = np.clip(np.floor(corners.max(axis=1) + 1e-9), -1, shape - 1).astype(np.int64)
        hi = np.where(corners.max(axis=1) < 0, -1, hi)
        lo = np.where(corners.min(axis=1) > shape - 1, shape, lo)
        extent = np.maximum(hi - lo + 1, 0)
        keep = np.all(extent > 0, axis=1)
        groups, inverse = np.unique(extent[keep], axis=0, return_inverse=True)
        members_all = np.flatnonzero(keep)
        k = NODES[kind]
        for gi, e in enumerate(groups):
            members = members_all[inverse.ravel() == gi]
            offsets = np.stack(np.meshgrid(*[np.arange(n) for n in e], indexing="ij"), axis=-1).reshape(-1, 3)
            block = max(1, CPU_BLOCK // len(offsets))
            for start in range(0, len(members), block):
                idx = members[start : start + block]
                vox = lo[idx, None, :] + offsets[None, :, :]
                w, inside = _weights(kind, corners[idx], vox.astype(np.float64))
                rows, cols = np.nonzero(inside)
                if not len(rows):
                    continue
                v = vox[rows, cols]
                out_flat.append(flat_index(v, shape))
                out_cell.append(cells[idx][rows])
                padded_nodes = np.zeros((len(rows), 8), dtype=np.int64)
                padded_w = np.zeros((len(rows), 8))
                padded_nodes[:, :k] = nodes[idx][rows]
                padded_w[:, :k] = w[rows, cols]
                out_nodes.append(padded_nodes)
                out_w.append(padded_w)
                np.add.at(hits, cells[idx][rows], 1)
    if not out_flat:
        return (np.zeros(0, np.int64),) * 2 + (np.zeros((0, 8), np.int64), np.zeros((0, 8))), hits
    return (np.concatenate(out_flat), np.concatenate(out_cell), np.concatenate(out_nodes), np.concatenate(out_w)), hits


def cell_centroids_and_volumes(plan: ScanPlan) -> tuple[np.ndarray, np.ndarray]:
    """(C, 3) centroids in index coordinates and (C,) volumes (index units) of every cell."""
    from .fe_cells import HEX_TETS, WEDGE_TETS

    sums = np.zeros((plan.cell_count, 3))
    counts = np.zeros(plan.cell_count)
    volumes = np.zeros(plan.cell_count)
    for kind, nodes in plan.primitives.nodes.items():
        cells = plan.primitives.cell[kind]
        corners = plan.index_points[nodes]
        np.add.at(sums, cells, corners.sum(axis=1))
        np.add.at(counts, cells, corners.shape[1])
        tets = {"tetra": ((0, 1, 2, 3),), "hexahedron": HEX_TETS, "wedge": WEDGE_TETS}[kind]
        vol = sum(np.abs(tet_volumes(corners[:, list(t)])) for t in tets)
        np.add.at(volumes, cells, vol)
    return sums / np.maximum(counts, 1)[:, None], volumes


def fill_sub_voxel_cells(plan: ScanPlan, hits, owned, values_by_field) -> tuple[np.ndarray, int]:
    """Voxels no cell owns that hold the centroid of cells containing no voxel centre:
    the volume-weighted mean of those cells' centroid values. Returns (filled mask, count)."""
    shape = np.asarray(plan.grid.shape)
    alive = np.zeros(plan.cell_count, dtype=bool)
    for cells in plan.primitives.cell.values():
        alive[cells] = True
    tiny = np.flatnonzero(alive & (hits == 0))
    filled = np.zeros(int(np.prod(shape)), dtype=bool)
    if not len(tiny):
        return filled, 0
    centroids, volumes = cell_centroids_and_volumes(plan)
    vox = np.rint(centroids[tiny]).astype(np.int64)
    inside = np.all((vox >= 0) & (vox < shape), axis=1)
    tiny, vox = tiny[inside], vox[inside]
    flat = flat_index(vox, shape)
    free = ~owned[flat]
    tiny, flat = tiny[free], flat[free]
    weight = np.bincount(flat, volumes[tiny], minlength=filled.size)
    filled[flat] = True
    node_mean = _centroid_values(plan)
    for (name, kind, values), out in zip(plan.fields, values_by_field, strict=True):
        per_cell = values[tiny] if kind == "cell" else node_mean[name][tiny]
        total = np.bincount(flat, volumes[tiny] * per_cell, minlength=filled.size)
        out[filled] = total[filled] / np.where(weight[filled] > 0, weight[filled], 1.0)
    return filled, len(tiny)


def _centroid_values(plan: ScanPlan) -> dict:
    """Per field with point data: each cell's mean node value (its interpolation at the centroid)."""
    out = {}
    for name, kind, values in plan.fields:
        if kind != "point":
            continue
        sums = np.zeros(plan.cell_count)
        counts = np.zeros(plan.cell_count)
        for prim_kind, nodes in plan.primitives.nodes.items():
            cells = plan.primitives.cell[prim_kind]
            np.add.at(sums, cells, values[nodes].sum(axis=1))
            np.add.at(counts, cells, nodes.shape[1])
        out[name] = sums / np.maximum(counts, 1)
    return out


def scan_convert_cpu(plan: ScanPlan) -> tuple[dict, np.ndarray, ScanReport]:
    """The CPU reference: name -> (nx, ny, nz) float32 grids, the (nx, ny, nz) active mask, the report."""
    shape = plan.grid.shape
    (flat, cell, nodes, weights), hits = inside_pairs(plan)
    # The owner of a voxel: the lowest cell index containing its centre.
    order = np.lexsort((cell, flat))
    flat, cell, nodes, weights = flat[order], cell[order], nodes[order], weights[order]
    first = np.ones(len(flat), dtype=bool)
    first[1:] = flat[1:] != flat[:-1]
    flat, cell, nodes, weights = flat[first], cell[first], nodes[first], weights[first]
    size = int(np.prod(shape))
    owned = np.zeros(size, dtype=bool)
    owned[flat] = True
    outs = []
    for _name, kind, values in plan.fields:
        out = np.zeros(size)
        if kind == "cell":
            out[flat] = values[cell]
        else:
            out[flat] = np.einsum("ik,ik->i", weights, values[nodes])
        outs.append(out)
    filled, sub_voxel = fill_sub_voxel_cells(plan, hits, owned, outs)
    active = owned | filled
    grids = {name: out.reshape(shape).astype(np.float32) for (name, _, _), out in zip(plan.fields, outs, strict=True)}
    report = ScanReport(plan.cell_count, int(active.sum()), sub_voxel, plan.primitives.notes())
    return grids, active.reshape(shape), report
