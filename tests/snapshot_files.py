"""SPH snapshots the tests write (SWIFT's layout, through h5py)."""

from __future__ import annotations

import h5py
import numpy as np


def write_clustered_snapshot(path, n=6000, seed=3, halo_h=(0.2, 1.6)):
    """A SWIFT-like snapshot: a dense clump of small particles in a sparse halo of large ones,
    so the deposit uses the cell integrals, sub-points, two or more coarse levels, and
    particles whose support crosses tile faces."""
    rng = np.random.default_rng(seed)
    clump = rng.normal(0.0, 0.6, size=(n // 2, 3))
    halo = rng.uniform(-4.0, 4.0, size=(n - n // 2, 3))
    positions = np.concatenate([clump, halo])
    h = np.concatenate([rng.uniform(0.03, 0.15, n // 2), rng.uniform(*halo_h, n - n // 2)])
    masses = rng.uniform(0.5, 1.5, n)
    density = masses / h**3
    velocity = np.stack([-positions[:, 1], positions[:, 0], 0.3 * positions[:, 2]], axis=1)
    temperature = 1e4 * (1 + positions[:, 0] ** 2)
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs["NumPart_ThisFile"] = np.array([n, 0, 0, 0, 0, 0])
        g = f.create_group("PartType0")
        g.create_dataset("Coordinates", data=positions, chunks=(1000, 3))
        g.create_dataset("SmoothingLengths", data=h.astype(np.float32), chunks=(1000,))
        g.create_dataset("Masses", data=masses.astype(np.float32))
        g.create_dataset("Densities", data=density.astype(np.float32))
        g.create_dataset("Velocities", data=velocity.astype(np.float32))
        g.create_dataset("Temperatures", data=temperature.astype(np.float32))
        g.create_dataset("ParticleIDs", data=np.arange(n))
    return path


def sort_into_cells(path, cells: int = 4):
    """Rewrite a snapshot as SWIFT writes its particles: sorted by top-level cell (``cells``
    a side over the particles' box), with ``Cells/Counts/PartType0``, ``Cells/Offsets/PartType0``
    and ``Cells/Centres``."""
    with h5py.File(path, "r+") as f:
        group = f["PartType0"]
        positions = group["Coordinates"][()]
        lo, hi = positions.min(axis=0), positions.max(axis=0)
        size = (hi - lo) / cells * (1 + 1e-9)
        index = np.minimum(((positions - lo) / size).astype(int), cells - 1)
        flat = np.ravel_multi_index(index.T, (cells,) * 3)
        order = np.argsort(flat, kind="stable")
        for key in list(group):
            values = group[key][()][order]
            del group[key]
            group.create_dataset(key, data=values)
        counts = np.bincount(flat, minlength=cells**3)
        offsets = np.concatenate([[0], np.cumsum(counts)[:-1]])
        centres = lo + (np.stack(np.unravel_index(np.arange(cells**3), (cells,) * 3), axis=1) + 0.5) * size
        meta = f.create_group("Cells")
        meta.create_dataset("Counts/PartType0", data=counts)
        meta.create_dataset("Offsets/PartType0", data=offsets)
        meta.create_dataset("Centres", data=centres)
        meta.create_group("Meta-data").attrs["size"] = size
    return path
