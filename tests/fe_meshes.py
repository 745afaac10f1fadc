"""Small FE meshes for the scan-conversion tests, built from numpy (no files)."""

from __future__ import annotations

import numpy as np

HEX_TO_WEDGES = ((0, 1, 2, 4, 5, 6), (0, 2, 3, 4, 6, 7))
HEX_TO_TETS = ((0, 1, 2, 6), (0, 2, 3, 6), (0, 3, 7, 6), (0, 7, 4, 6), (0, 4, 5, 6), (0, 5, 1, 6))
HEX_TO_PYRAMIDS = None  # pyramids are tested through the split in fe_cells


def jittered_hexes(n=6, jitter=0.25, seed=0, lo=0.0, hi=1.0, keep=None):
    """(points, hexahedra) of the core's jittered n^3 cell mesh over [lo, hi]^3;
    ``keep(centre) -> bool`` drops cells."""
    from volviz.core.analytic_fields import jittered_hex_mesh

    points, cells = jittered_hex_mesh(n, jitter, seed, lo, hi)
    if keep is not None:
        d = (hi - lo) / n
        i, j, k = (c.ravel() for c in np.meshgrid(*(np.arange(n),) * 3, indexing="ij"))
        centres = lo + (np.stack([i, j, k], axis=1) + 0.5) * d
        cells = cells[np.array([bool(keep(c)) for c in centres], dtype=bool)]
    return points, cells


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
