"""Cell geometry for scan conversion: shape functions, quality checks, and the
split of every cell into the primitives the scan converter rasterises.

Primitives (VTK node order):

* ``tetra`` (4 nodes): barycentric coordinates, linear interpolation.
* ``hexahedron`` (8 nodes), reference cube [-1, 1]^3, trilinear shape
  functions N_i = (1 + xi xi_i)(1 + eta eta_i)(1 + zeta zeta_i) / 8; the
  inverse map by Newton's method (``NEWTON_ITERATIONS`` at most).
* ``wedge`` (6 nodes), reference (r, s) in the unit triangle, t in [-1, 1]:
  N = ((1 - r - s), r, s) x ((1 - t) / 2, (1 + t) / 2); inverse by Newton.
* ``pyramid`` cells become two tetrahedra (their rational interpolation
  reduces to linear on each half; a documented simplification).

A hexahedron or wedge whose corner Jacobians all have one sign is valid (all
negative: mirrored node order, repaired by renumbering); mixed signs (a
tangled cell) keep the cell's own map, whose faces match the neighbours'; a
(near-)zero corner Jacobian (repeated nodes, a collapsed cell) splits it into
tetrahedra, each kept when its volume is not (near-)zero. All are counted
with their first cell indices.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

NEWTON_ITERATIONS = 12
# Reference-coordinate slack of the inside test (both the CPU reference and the GPU use it).
INSIDE_EPS = 1e-6
# A cell whose |volume| is below this fraction of its bounding-box volume is degenerate.
DEGENERATE_VOLUME = 1e-10

HEX_CORNERS = np.array(
    [[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]], float
)
# For each hexahedron corner, its three neighbours along +xi, +eta, +zeta (reference orientation).
HEX_CORNER_EDGES = ((1, 3, 4), (2, 0, 5), (3, 1, 6), (0, 2, 7), (7, 5, 0), (4, 6, 1), (5, 7, 2), (6, 4, 3))
HEX_MIRROR = (0, 3, 2, 1, 4, 7, 6, 5)
HEX_TETS = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
WEDGE_CORNER_EDGES = ((1, 2, 3), (2, 0, 4), (0, 1, 5), (5, 4, 0), (3, 5, 1), (4, 3, 2))
WEDGE_MIRROR = (0, 2, 1, 3, 5, 4)
WEDGE_TETS = ((0, 1, 2, 5), (0, 1, 5, 4), (0, 4, 5, 3))
PYRAMID_TETS = ((0, 1, 2, 4), (0, 2, 3, 4))


def tet_volumes(corners: np.ndarray) -> np.ndarray:
    """(C,) signed volumes of (C, 4, 3) tetrahedra (positive for VTK order)."""
    a, b, c = (corners[:, i] - corners[:, 0] for i in (1, 2, 3))
    return np.einsum("ij,ij->i", np.cross(a, b), c) / 6.0


def corners_by_axis(points: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """(3, k, C) coordinates of (C, k) cells' corners, gathered straight into rows that
    are contiguous over the cells (what the vectorised checks below read)."""
    return np.ascontiguousarray(points.T)[:, nodes.T]


def corner_jacobians(by_axis: np.ndarray, edges) -> np.ndarray:
    """(C, n corners) determinant of the three edge vectors at each corner (orientation-signed),
    of (3, k, C) corners (``corners_by_axis``)."""
    count = by_axis.shape[2]
    out = np.empty((len(edges), count))
    # Every temporary is a reused buffer: fresh (C,) arrays per operation cost more in page
    # faults than the arithmetic does.
    e1, e2, e3 = (np.empty((3, count)) for _ in range(3))
    t1, t2 = np.empty(count), np.empty(count)
    for i, (a, b, c) in enumerate(edges):
        np.subtract(by_axis[:, a], by_axis[:, i], out=e1)
        np.subtract(by_axis[:, b], by_axis[:, i], out=e2)
        np.subtract(by_axis[:, c], by_axis[:, i], out=e3)
        row = out[i]
        row[:] = 0.0
        for x, y, z in ((1, 2, 0), (2, 0, 1), (0, 1, 2)):  # (e1 x e2)_z e3_z, term by term
            np.multiply(e1[x], e2[y], out=t1)
            np.multiply(e1[y], e2[x], out=t2)
            np.subtract(t1, t2, out=t1)
            np.multiply(t1, e3[z], out=t1)
            np.add(row, t1, out=row)
    return out.T


@dataclass
class Primitives:
    """What the scan converter rasterises, with the cell each piece belongs to.

    nodes[kind] : (n, k) node indices; cell[kind] : (n,) global cell index.
    """

    nodes: dict = field(default_factory=dict)
    cell: dict = field(default_factory=dict)
    inverted: list = field(default_factory=list)  # global cell indices renumbered
    tangled: list = field(default_factory=list)  # mixed-sign corner Jacobians, kept
    split: list = field(default_factory=list)  # split into tetrahedra
    degenerate: list = field(default_factory=list)  # skipped (or pieces skipped)

    def add(self, kind, nodes, cells):
        if len(nodes):
            self.nodes.setdefault(kind, []).append(np.asarray(nodes, dtype=np.int64))
            self.cell.setdefault(kind, []).append(np.asarray(cells, dtype=np.int64))

    def done(self) -> Primitives:
        for d in (self.nodes, self.cell):
            for k in list(d):
                d[k] = np.concatenate(d[k])
        return self

    def notes(self) -> list[str]:
        notes = []
        for label, cells in (
            ("inverted cells renumbered", self.inverted),
            ("tangled cells (corner Jacobians of both signs) kept with their own map", self.tangled),
            ("tangled or collapsed cells split into tetrahedra", self.split),
            ("degenerate (zero-volume) cells or pieces skipped", self.degenerate),
        ):
            if cells:
                cells = np.unique(cells)
                notes.append(f"{len(cells)} {label} (first: {', '.join(str(int(c)) for c in cells[:5])})")
        return notes


def _box_volume(by_axis):
    """(C,) volume of each cell's bounding box, of (3, k, C) corners."""
    return np.prod(by_axis.max(axis=1) - by_axis.min(axis=1), axis=0)


def _add_tets(prims: Primitives, points, tets, cells):
    """Tetrahedra with positive volume (inverted ones renumbered, flat ones dropped)."""
    corners = points[tets]
    vol = tet_volumes(corners)
    scale = np.maximum(_box_volume(corners.transpose(2, 1, 0)), np.finfo(float).tiny)
    flat = np.abs(vol) <= DEGENERATE_VOLUME * scale
    prims.degenerate += cells[flat].tolist()
    flip = (vol < 0) & ~flat
    tets = tets.copy()
    tets[flip] = tets[flip][:, [0, 2, 1, 3]]
    prims.add("tetra", tets[~flat], cells[~flat])
    return flip


def primitives_of(mesh) -> Primitives:
    """Split a mesh's cells into valid tetrahedra, hexahedra and wedges (see module docstring)."""
    prims = Primitives()
    points = mesh.points
    for kind, nodes in mesh.cells.items():
        cells = mesh.cell_ids[kind]
        if kind == "tetra":
            flip = _add_tets(prims, points, nodes, cells)
            prims.inverted += cells[flip].tolist()
            continue
        if kind == "pyramid":
            for tet in PYRAMID_TETS:
                _add_tets(prims, points, nodes[:, tet], cells)
            continue
        edges, mirror, tets = (
            (HEX_CORNER_EDGES, HEX_MIRROR, HEX_TETS)
            if kind == "hexahedron"
            else (WEDGE_CORNER_EDGES, WEDGE_MIRROR, WEDGE_TETS)
        )
        by_axis = corners_by_axis(points, nodes)
        jac = corner_jacobians(by_axis, edges)
        scale = np.maximum(_box_volume(by_axis), np.finfo(float).tiny)[:, None]
        tiny = np.abs(jac) <= DEGENERATE_VOLUME * scale
        positive = np.all((jac > 0) & ~tiny, axis=1)
        negative = np.all((jac < 0) & ~tiny, axis=1)
        prims.add(kind, nodes[positive], cells[positive])
        prims.add(kind, nodes[negative][:, mirror], cells[negative])
        prims.inverted += cells[negative].tolist()
        # Mixed signs without a vanishing corner: a tangled (strongly distorted) cell. It keeps
        # its own trilinear map, so its faces still match its neighbours' (splitting it would
        # open slivers between them); Newton finds a preimage where the map folds.
        tangled = ~(positive | negative) & ~np.any(tiny, axis=1)
        prims.add(kind, nodes[tangled], cells[tangled])
        prims.tangled += cells[tangled].tolist()
        rest = ~(positive | negative | tangled)
        if rest.any():
            prims.split += cells[rest].tolist()
            for tet in tets:
                _add_tets(prims, points, nodes[rest][:, tet], cells[rest])
    return prims.done()


# -- shape functions and inverse maps (float64, vectorised over points) --------------------------


def hex_shape(xi: np.ndarray) -> np.ndarray:
    """(..., 8) trilinear shape functions at (..., 3) reference points."""
    return np.prod(1.0 + xi[..., None, :] * HEX_CORNERS, axis=-1) / 8.0


def hex_shape_derivatives(xi: np.ndarray) -> np.ndarray:
    """(..., 8, 3) dN_i / d xi_j."""
    f = 1.0 + xi[..., None, :] * HEX_CORNERS  # (..., 8, 3)
    out = np.empty(f.shape)
    for j in range(3):
        others = [k for k in range(3) if k != j]
        out[..., j] = HEX_CORNERS[:, j] * f[..., others[0]] * f[..., others[1]] / 8.0
    return out


def wedge_shape(rst: np.ndarray) -> np.ndarray:
    r, s, t = rst[..., 0], rst[..., 1], rst[..., 2]
    tri = np.stack([1.0 - r - s, r, s], axis=-1)
    return np.concatenate([tri * ((1.0 - t) / 2)[..., None], tri * ((1.0 + t) / 2)[..., None]], axis=-1)


def wedge_shape_derivatives(rst: np.ndarray) -> np.ndarray:
    r, s, t = rst[..., 0], rst[..., 1], rst[..., 2]
    lo, hi = (1.0 - t) / 2, (1.0 + t) / 2
    tri = np.stack([1.0 - r - s, r, s], axis=-1)
    dtri_dr = np.broadcast_to(np.array([-1.0, 1.0, 0.0]), tri.shape)
    dtri_ds = np.broadcast_to(np.array([-1.0, 0.0, 1.0]), tri.shape)
    d_dr = np.concatenate([dtri_dr * lo[..., None], dtri_dr * hi[..., None]], axis=-1)
    d_ds = np.concatenate([dtri_ds * lo[..., None], dtri_ds * hi[..., None]], axis=-1)
    d_dt = np.concatenate([-tri / 2, tri / 2], axis=-1)
    return np.stack([d_dr, d_ds, d_dt], axis=-1)


SHAPES = {"hexahedron": (hex_shape, hex_shape_derivatives), "wedge": (wedge_shape, wedge_shape_derivatives)}
START = {"hexahedron": np.zeros(3), "wedge": np.array([1.0 / 3.0, 1.0 / 3.0, 0.0])}


def inverse_map(kind: str, corners: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reference coordinates of (n, m, 3) points in (n, k, 3) cells by Newton's method.

    Returns (xi (n, m, 3), converged (n, m) bool); singular steps stop where they are.
    """
    shape, dshape = SHAPES[kind]
    xi = np.broadcast_to(START[kind], points.shape).copy()
    converged = np.zeros(points.shape[:2], dtype=bool)
    size = np.linalg.norm(corners.max(axis=1) - corners.min(axis=1), axis=1)[:, None]
    for _ in range(NEWTON_ITERATIONS):
        x = np.einsum("nmk,nkd->nmd", shape(xi), corners)
        residual = x - points
        converged = np.linalg.norm(residual, axis=-1) <= 1e-10 * size
        if converged.all():
            break
        jac = np.einsum("nmkj,nkd->nmdj", dshape(xi), corners)  # dx_d / dxi_j
        det = np.linalg.det(jac)
        ok = np.abs(det) > 1e-300
        step = np.zeros_like(xi)
        step[ok] = np.linalg.solve(jac[ok], residual[ok][..., None])[..., 0]
        # Keep iterates bounded: far outside the cell the answer is just "outside".
        xi = np.clip(xi - step, -4.0, 4.0)
    return xi, converged


def inside_reference(kind: str, xi: np.ndarray, eps: float = INSIDE_EPS) -> np.ndarray:
    if kind == "hexahedron":
        return np.all(np.abs(xi) <= 1.0 + eps, axis=-1)
    r, s, t = xi[..., 0], xi[..., 1], xi[..., 2]
    return (r >= -eps) & (s >= -eps) & (r + s <= 1.0 + eps) & (np.abs(t) <= 1.0 + eps)
