"""Small FE meshes for the scan-conversion tests, built from numpy (no files)."""

from __future__ import annotations

import numpy as np

HEX_TO_WEDGES = ((0, 1, 2, 4, 5, 6), (0, 2, 3, 4, 6, 7))
HEX_TO_TETS = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
HEX_TO_PYRAMIDS = None  # pyramids are tested through the split in fe_cells


def jittered_hexes(n=6, jitter=0.25, seed=0, lo=0.0, hi=1.0, keep=None):
    """(points, hexahedra) of an n^3 grid of cells over [lo, hi]^3, interior nodes jittered
    by up to ``jitter`` cell sizes (not parallelepipeds); ``keep(centre) -> bool`` drops cells."""
    rng = np.random.default_rng(seed)
    a = np.linspace(lo, hi, n + 1)
    points = np.stack(np.meshgrid(a, a, a, indexing="ij"), axis=-1).reshape(-1, 3)
    d = (hi - lo) / n
    inner = np.all((points > lo + 1e-9) & (points < hi - 1e-9), axis=1)
    points[inner] += rng.uniform(-jitter * d, jitter * d, (int(inner.sum()), 3))

    def node(i, j, k):
        return (i * (n + 1) + j) * (n + 1) + k

    cells = []
    for i in range(n):
        for j in range(n):
            for k in range(n):
                if keep is not None and not keep(lo + (np.array([i, j, k]) + 0.5) * d):
                    continue
                cells.append(
                    [node(i, j, k), node(i + 1, j, k), node(i + 1, j + 1, k), node(i, j + 1, k),
                     node(i, j, k + 1), node(i + 1, j, k + 1), node(i + 1, j + 1, k + 1), node(i, j + 1, k + 1)]
                )  # fmt: skip
    return points, np.array(cells, dtype=np.int64)


def fe_mesh(core, points, cells_by_kind, point_data=None, cell_data=None):
    """An FEMesh with global cell ids in the order of the dict."""
    ids, start = {}, 0
    for kind, cells in cells_by_kind.items():
        ids[kind] = np.arange(start, start + len(cells))
        start += len(cells)
    return core.fe_mesh.FEMesh(points, dict(cells_by_kind), ids, point_data or {}, cell_data or {})


def voxel_centres(grid):
    ijk = np.stack(np.meshgrid(*[np.arange(n) for n in grid.shape], indexing="ij"), axis=-1)
    return np.asarray(grid.origin) + ijk * np.asarray(grid.spacing)


def linear(x):
    return 2.0 * x[..., 0] - 3.0 * x[..., 1] + 0.5 * x[..., 2] + 1.0
