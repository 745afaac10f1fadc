"""FE scan conversion: the VolViz GPU pass and CPU reference beside VTK, on the same
jittered hexahedral mesh, field and voxel centres, in one run.

    .venv/bin/python benchmarks/fe_benchmark.py [--cells-per-side 58] [--resolution 128]
        [--repeats 3] [--no-cpu-reference] [--out out/bench-fe] [--smoke]

Rows: the compute pass VolViz uses, the render-target formulation it was measured
against (benchmarks/fe_slices_variant.py), the CPU reference and VTK.

Input: 58^3 = 195,112 hexahedra over the unit cube, interior nodes jittered by
up to 0.25 cell (fixed seed), point data f = sin(3x) cos(2y) + z^2. Columns: wall
seconds (minimum of the repeats after an untimed run; the CPU reference once),
process CPU seconds, active voxels, and the max / RMS error against the analytic
f at the active voxels. VTK 9 (vtkProbeFilter on an image whose points are the
VolViz voxel centres, 2 SMP threads) runs in its own process (its row left out where
VTK is not installed).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import harness
import numpy as np
from fe_slices_variant import scan_convert_slices
from harness import timed

from fe_meshes import fe_mesh, jittered_hexes, voxel_centres

HERE = harness.HERE
SMOKE = {"cells_per_side": 6, "resolution": 16, "repeats": 1}


def smooth(x):
    return np.sin(3.0 * x[..., 0]) * np.cos(2.0 * x[..., 1]) + x[..., 2] ** 2


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells-per-side", type=int, default=58)
    parser.add_argument("--resolution", type=int, default=128)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--no-cpu-reference", action="store_true", help="skip the (90 s) CPU reference row")
    parser.add_argument("--out", type=Path, default=Path("out/bench-fe"))
    args = harness.parse_args(parser, SMOKE, argv)
    args.out.mkdir(parents=True, exist_ok=True)
    addon = harness.open_addon()
    core = addon.core
    addon.gpu_shaders.gpu_context.init_gpu()
    import meshio

    points, hexes = jittered_hexes(n=args.cells_per_side, jitter=0.25, seed=11)
    f = smooth(points)
    mesh_path = args.out / f"hexes_{args.cells_per_side}.vtu"
    meshio.write(mesh_path, meshio.Mesh(points, [("hexahedron", hexes)], point_data={"f": f}))
    mesh = fe_mesh(core, points, {"hexahedron": hexes}, {"f": f})
    grid = core.sph_grid.make_grid(np.zeros(3), np.ones(3), resolution=args.resolution)
    exact = smooth(voxel_centres(grid))
    rows = []

    def row(label, wall, cpu, values, active):
        err = (np.asarray(values, np.float64) - exact)[active]
        rows.append(
            {
                "method": label,
                "cells": len(hexes),
                "wall_s": wall,
                "cpu_s": cpu,
                "active_voxels": int(active.sum()),
                "max_error": float(np.abs(err).max()),
                "rms_error": float(np.sqrt(np.mean(err**2))),
            }
        )
        print(_format(rows[-1]), flush=True)

    def gpu():
        return addon.gpu_shaders.scan_convert.scan_convert_gpu(core.scan_convert.plan_scan(mesh, grid, ["f"]))

    def cpu():
        return core.scan_convert.scan_convert_cpu(core.scan_convert.plan_scan(mesh, grid, ["f"]))

    wall, cpu_s, (grids, active, _) = timed(gpu, args.repeats)
    row("VolViz GPU (compute, owner + value passes)", wall, cpu_s, grids["f"], active)

    def slices():  # the render-target formulation, for the comparison the issue asks for
        return scan_convert_slices(addon, core.scan_convert.plan_scan(mesh, grid, ["f"]))

    wall, cpu_s, (sgrids, sactive, _) = timed(slices, args.repeats)
    row("VolViz GPU (slices as render targets, depth test; not used)", wall, cpu_s, sgrids["f"], sactive)
    if not args.no_cpu_reference:
        wall, cpu_s, (cgrids, cactive, _) = timed(cpu, 0)
        row("VolViz CPU reference", wall, cpu_s, cgrids["f"], cactive)
    if harness.peer_installed("vtk"):
        prefix = str(args.out / "vtk_probe")
        subprocess.run(
            [
                sys.executable,
                str(HERE / "vtk_fe_peer.py"),
                str(mesh_path),
                prefix,
                *map(str, grid.origin),
                str(grid.spacing[0]),
                *map(str, grid.shape),
                "--repeats",
                str(args.repeats),
            ],
            check=True,
        )
        info = json.loads(Path(prefix + ".json").read_text())
        row(
            f"VTK {info['version']} vtkProbeFilter, 2 threads",
            info["wall"],
            info["cpu"],
            np.load(prefix + ".npy"),
            np.load(prefix + "_mask.npy"),
        )
    table = _table(rows)
    print(table)
    (args.out / "fe_benchmark.md").write_text(table + "\n")
    (args.out / "fe_benchmark.json").write_text(json.dumps(rows, indent=2))
    return 0


def _cells(r) -> list:
    return [r["method"], r["cells"], f"{r['wall_s']:.2f}", f"{r['cpu_s']:.2f}", r["active_voxels"]] + [
        f"{r['max_error']:.2e}",
        f"{r['rms_error']:.2e}",
    ]


def _format(r) -> str:
    return harness.table_row(_cells(r))


def _table(rows) -> str:
    columns = ["method", "cells", "wall s", "CPU s", "active voxels", "max error", "RMS error"]
    text = harness.markdown_table(columns, [_cells(r) for r in rows])
    ours = rows[0]
    peer = rows[-1]
    if peer["method"].startswith("VTK"):
        text += f"\n\nVTK / VolViz GPU = {peer['wall_s'] / ours['wall_s']:.2f}x"
    return text


if __name__ == "__main__":
    raise SystemExit(main())
