"""Sarracen's 3D grid interpolation on a particle file, in its own process
(numba's LLVM and Blender's are kept apart). Called by sph_benchmark.py:

    python sarracen_peer.py INPUT.npz OUT_PREFIX RESOLUTION X0 Y0 Z0 SIDE [--repeats N]

INPUT holds pos (N, 3), h (N,), m (N,). Writes OUT_PREFIX.npy (the density grid,
indexed [i, j, k] = x, y, z) and OUT_PREFIX.json (wall and CPU seconds, min of the
repeats after one untimed run that compiles the numba kernels).
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np


def main(argv):
    import numba

    numba.set_num_threads(2)
    import pandas as pd
    import sarracen

    path, prefix, n, x0, y0, z0, side = argv[:7]
    repeats = int(argv[argv.index("--repeats") + 1]) if "--repeats" in argv else 3
    n, x0, y0, z0, side = int(n), float(x0), float(y0), float(z0), float(side)
    data = np.load(path)
    pos, h, m = data["pos"], data["h"], data["m"]
    frame = pd.DataFrame({"x": pos[:, 0], "y": pos[:, 1], "z": pos[:, 2], "h": h, "m": m, "rho": np.ones(len(h))})
    sdf = sarracen.SarracenDataFrame(frame)

    def run():
        # Interpolating rho = 1 with weights m / rho gives sum_j m_j W: the mass density.
        return sdf.sph_interpolate(
            "rho",
            x_pixels=n,
            y_pixels=n,
            z_pixels=n,
            xlim=(x0, x0 + side),
            ylim=(y0, y0 + side),
            zlim=(z0, z0 + side),
            normalize=False,
            hmin=False,
        )

    run()
    walls, cpus = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        grid = run()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    # Sarracen returns [z, y, x].
    np.save(prefix + ".npy", np.ascontiguousarray(np.asarray(grid, dtype=np.float64).transpose(2, 1, 0)))
    with open(prefix + ".json", "w") as f:
        json.dump({"wall": min(walls), "cpu": float(np.median(cpus)), "version": sarracen.__version__}, f)


if __name__ == "__main__":
    main(sys.argv[1:])
