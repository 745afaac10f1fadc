"""The outer surface of a volume mesh: the faces that exactly one cell uses."""

from __future__ import annotations

import numpy as np

# Faces of each linear cell (VTK node order), outward for a positively oriented cell.
CELL_FACES = {
    "tetra": ((0, 2, 1), (0, 1, 3), (1, 2, 3), (0, 3, 2)),
    "hexahedron": ((0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)),
    "wedge": ((0, 1, 2), (3, 5, 4), (0, 3, 4, 1), (1, 4, 5, 2), (2, 5, 3, 0)),
    "pyramid": ((0, 3, 2, 1), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)),
}


def outer_faces(mesh) -> list:
    """Node-index lists of the boundary faces (shared faces appear twice and are dropped)."""
    faces = []
    for kind, nodes in mesh.cells.items():
        for face in CELL_FACES[kind]:
            faces.append(nodes[:, face])
    by_size = {}
    for f in faces:
        by_size.setdefault(f.shape[1], []).append(f)
    out = []
    for group in by_size.values():
        block = np.concatenate(group)
        key = np.sort(block, axis=1)
        _, index, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
        out += [tuple(int(v) for v in block[i]) for i in index[counts == 1]]
    return out
